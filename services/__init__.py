"""COLMAR's asynchronous evaluation service (3DGS and metrics jobs on Ray)."""
