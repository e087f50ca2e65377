"""The exit codes of ``vgmvs run``, ``vgmvs collect`` and ``vgmvs teach``: what a script reads from a command's end
(README, each command's ``--help``).

A bench keeps every ending as a result (trials.jsonl); only a single run turns it into a code.
"""

from __future__ import annotations

from vgmvs.types import RunResult

DONE = 0  # converged and the task done (or the scene has no task check; a dry run that hit no limit)
BAD_INPUT = 2  # a config or argument error: nothing moved (cli.user_error)
NOT_CONVERGED = 3  # not converged (timeout, estimator failures, a simulated arm's refusal) or the task failed
FAULT = 4  # a safety stop, a robot error (vendor reflex, stop, lost link, camera) or a component's exception
INTERRUPTED = 130  # Ctrl-C (128 + SIGINT, as shells report it); the arm was stopped

# Reasons of a trial stopped by a fault rather than ending as an outcome (vgmvs.types.REASONS); "safety: ..." too.
# A simulated arm's "collision", "unreachable", "workspace" and "joint_limit" are outcomes, as in the paper's tables.
FAULT_REASONS = frozenset({"error", "reflex", "protective_stop", "emergency_stop", "connection_lost", "robot_error",
                           "camera"})

EPILOG = (f"exit codes: {DONE} converged and the task done (or no task check; a dry run that broke no limit), "
          f"{NOT_CONVERGED} not converged or the task failed, {FAULT} a safety stop, robot error or a component's "
          f"exception (the arm was stopped), {BAD_INPUT} bad config or arguments, {INTERRUPTED} interrupted (Ctrl-C)")


def is_fault(reason: str) -> bool:
    """A trial or command stopped by a fault (a safety stop, a robot error), not ended as an outcome."""
    return reason.startswith("safety") or reason in FAULT_REASONS


def run_exit_code(result: RunResult, dry_run: bool = False) -> int:
    """The exit code of one trial's result."""
    reason = result.reason
    if reason == "interrupted":
        return INTERRUPTED
    if is_fault(reason):
        return FAULT
    if dry_run:  # the arm stands still, so a dry run ends by timeout: that is its normal end
        return DONE
    if reason == "converged" and result.success is not False:
        return DONE
    return NOT_CONVERGED


def _collect_epilog(done: str) -> str:
    return (f"exit codes: {DONE} {done}, {NOT_CONVERGED} the sweep ended early (the arm lost the spiral, a "
            f"simulated arm's refusal, frames missing), {FAULT} a safety stop, robot error or a component's "
            f"exception (the arm was stopped), {BAD_INPUT} bad config or arguments, {INTERRUPTED} interrupted "
            f"(Ctrl-C)")


COLLECT_EPILOG = _collect_epilog("the spiral recorded (or stopped at capture.max_frames, as asked)")
TEACH_EPILOG = _collect_epilog("the target taught (with --collect: and the spiral recorded)")


def robot_error_code(reason: str) -> int:
    """The exit code of a command ended by a RobotError with this ``reason``: a fault (safety stop, vendor reflex,
    lost link, camera), or a simulated arm's refusal ("collision", "unreachable", ...), an outcome."""
    return FAULT if is_fault(reason) else NOT_CONVERGED


def collect_exit_code(status: str, at_limit: bool = False) -> int:
    """The exit code of a collection's ``status`` (vgmvs.collect.CollectSummary): ``complete``, ``partial``
    (``at_limit``: stopped at capture.max_frames, as asked), ``tracking_error: ...``, ``robot_error: REASON: ...``,
    ``error: ...`` (a component's exception) or ``interrupted``."""
    kind, _, rest = status.partition(": ")
    if kind == "interrupted":
        return INTERRUPTED
    if kind == "robot_error":
        return robot_error_code(rest.split(":", 1)[0].strip())
    if kind == "error":
        return FAULT
    if kind == "complete" or (kind == "partial" and at_limit):
        return DONE
    return NOT_CONVERGED  # tracking_error, or partial: the sweep ended before its frames
