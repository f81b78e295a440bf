"""``python -m sb3_jsrl.zoo``: the same as the ``jsrl-zoo`` command."""

from sb3_jsrl.zoo.cli import main

main()
