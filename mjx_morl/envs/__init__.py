"""Environments: the Booster T1 MORL locomotion task."""
