"""Training: ``connector-bc train`` (MSE over the horizon, the paper's epoch-wise selection)."""
