"""Implicit Q-Learning (IQL) as an SB3 algorithm: the JSRL paper's offline-trained guide and its fine-tuned learner."""

from typing import TYPE_CHECKING

from sb3_jsrl.common.lazy import lazy_attributes

if TYPE_CHECKING:
    from sb3_jsrl.iql.iql import DOMAIN_SETTINGS, IQL, advantage_weights, expectile_loss
    from sb3_jsrl.iql.policies import CnnPolicy, IQLPolicy, MlpPolicy, MultiInputPolicy

# Imported when first used: `sb3-jsrl --help` imports sb3_jsrl.iql.cli, and with it this package, without torch.
__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        **dict.fromkeys(["DOMAIN_SETTINGS", "IQL", "advantage_weights", "expectile_loss"], "sb3_jsrl.iql.iql"),
        **dict.fromkeys(["CnnPolicy", "IQLPolicy", "MlpPolicy", "MultiInputPolicy"], "sb3_jsrl.iql.policies"),
    },
)

__all__ = [
    "DOMAIN_SETTINGS",
    "IQL",
    "CnnPolicy",
    "IQLPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
    "advantage_weights",
    "expectile_loss",
]
