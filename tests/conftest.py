"""Shared fixtures. Tests never reach the network (HF_HUB_OFFLINE=1 is set for every test)."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
