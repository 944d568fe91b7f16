"""Environments: imitation (pretraining), boxing and fencing (transfer)."""
