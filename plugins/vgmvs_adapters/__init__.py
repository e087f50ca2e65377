"""Metric adapters: closed-form Sim(3) (VGM-VS w/o FT) and camera-head fine-tuning with a learned hand–eye."""
