"""hitl_train: policies learned from hitl-flow recordings.

``hitl-train fit`` trains the thesis's MLP (§5.2.6) on the human-controlled ticks of recorded runs
(through ``hitl-flow export``'s NPZ) and exports it to ONNX with its contract; ``hitl-train loop``
is the thesis's Algorithm 1 on a running flow: after every episode with an intervention it retrains
from scratch on all human data so far and hot-swaps the model in. docs/training.md has the commands.
"""
