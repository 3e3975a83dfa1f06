"""The TorchRL environment, its action sets and reward terms, and the gymnasium wrapper."""
