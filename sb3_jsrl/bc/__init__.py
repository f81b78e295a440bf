"""Guides from data: behavioural cloning over Minari datasets, and warm-starting a learner from the BC network."""

from sb3_jsrl.bc.guide import BCGuide
from sb3_jsrl.bc.network import BCNetwork
from sb3_jsrl.bc.train import train_bc
from sb3_jsrl.bc.warm_start import warm_start_actor

__all__ = ["BCGuide", "BCNetwork", "train_bc", "warm_start_actor"]
