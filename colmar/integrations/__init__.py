"""Adapters that let other trainers use COLMAR's env and network (optional extras)."""
