"""naf-bench: a MuJoCo benchmark for one-shot dexterous grasp transfer.

Pipeline, one folder a stage, data flowing one way:
objects -> sim (world, cameras, clouds) -> features -> fields -> optim -> eval.
"""

__version__ = "0.1.0"
