"""Experiments: offline FSCIL benchmark, episode protocols, runs, sweeps, videos, reports."""
