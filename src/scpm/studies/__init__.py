"""Batch studies: singularity maps over the workspace and parameter sweeps of SC runs."""
