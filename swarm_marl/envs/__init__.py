"""Environment views over the one batched engine: PettingZoo, Gymnasium, TorchRL."""
