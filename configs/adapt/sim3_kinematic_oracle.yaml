# The sim3 fit with no model: an oracle that is wrong by a scale of 0.37, on a kinematic collection.
#   vgmvs collect configs/collect/kinematic.yaml --out data/kinematic --set capture.thin=30
#   vgmvs adapt configs/adapt/sim3_kinematic_oracle.yaml --dataset data/kinematic --out runs/adapt/sim3_oracle.json
# s comes out as 1/0.37; with a robot mount_error_deg, R recovers that rotation.
estimator:
  type: oracle
  scale: 0.37
  metric: false
adapter:
  type: sim3
