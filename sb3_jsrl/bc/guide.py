"""``BCGuide``: a trained behavioural-cloning network with SB3's ``predict``, saved without pickle."""

import hashlib
import json
import os
import pickle
import secrets
import warnings
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.utils import get_device, is_vectorized_observation

from sb3_jsrl.bc.network import BCNetwork, ObservationBatch, to_env_layout
from sb3_jsrl.bc.spaces_json import space_from_json, space_to_json
from sb3_jsrl.common.declared_sizes import check_declared_sizes, check_shapes_match, on_meta_device
from sb3_jsrl.common.model_loading import ACTIVATION_CLASSES, EXTRACTOR_CLASSES
from sb3_jsrl.common.observations import map_observation

FILE_FORMAT = "sb3-jsrl-bc-guide"
# Version 2 adds the digest ("sha256"); version 1 files (no digest) still load, with a warning.
FILE_VERSION = 2
_DIGEST_KEY = "sha256"
_METADATA_KEYS = ("observation_space", "action_space", "architecture", "normalization")
_ARCHITECTURE_KEYS = ("net_arch", "features_extractor_class", "features_extractor_kwargs", "activation_fn")


def class_path(cls: type) -> str:
    """:return: ``"module:QualName"`` of a class, as written in a guide file"""
    return f"{cls.__module__}:{cls.__qualname__}"


# The only classes a guide file may name: nothing is imported from a name in a file, and only these are ever built.
_KNOWN_CLASSES: dict[str, dict[str, type]] = {
    "features_extractor_class": {class_path(cls): cls for cls in EXTRACTOR_CLASSES},
    "activation_fn": {class_path(cls): cls for cls in ACTIVATION_CLASSES},
}


def known_class(key: str, name: Any, path: str | os.PathLike = "the guide file") -> type:
    """
    :param key: ``"features_extractor_class"`` or ``"activation_fn"``
    :param name: the ``"module:QualName"`` a guide file gives for it
    :param path: the file, for the error message
    :return: the class, from the fixed table of known extractors and activations
    :raises ValueError: if ``name`` is not in the table
    """
    table = _KNOWN_CLASSES[key]
    if not isinstance(name, str) or name not in table:
        raise ValueError(f"{os.fspath(path)}: {key} is {name!r}, which is not one of the known classes {sorted(table)}")
    return table[name]


def weights_digest(metadata: dict[str, Any], state_dict: dict[str, th.Tensor]) -> str:
    """
    :param metadata: the JSON metadata, without its digest
    :param state_dict: the network's tensors
    :return: the sha256, in hex, of the canonical metadata JSON and of every tensor's name, dtype, shape and bytes in
        name order
    """
    digest = hashlib.sha256(json.dumps(metadata, sort_keys=True, allow_nan=False).encode())
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.reshape(-1).view(th.uint8).numpy().tobytes())
    return digest.hexdigest()


class BCGuide:
    """
    A behavioural-cloning policy, usable as a guide by ``JSRLCallback`` and ``JSRLVecEnvWrapper`` (it has SB3's
    ``predict`` and the ``observation_space`` / ``action_space`` the core checks against the env). Made by
    :func:`~sb3_jsrl.bc.train_bc` or :meth:`BCGuide.load`.

    :param network: the trained network
    :param architecture: the JSON-safe arguments that rebuild the network (see :meth:`save`)
    :param training: JSON-safe facts about training (dataset, sizes, seed, losses), kept in the saved file
    """

    def __init__(self, network: BCNetwork, architecture: dict[str, Any], training: dict[str, Any] | None = None) -> None:
        self.network = network.eval()
        self.architecture = architecture
        self.training = training or {}
        self.observation_space: spaces.Space = network.observation_space
        self.action_space: spaces.Space = network.action_space

    @property
    def device(self) -> th.device:
        """The torch device of the network."""
        return next(self.network.parameters()).device

    @property
    def train_losses(self) -> list[float]:
        """Mean training loss per epoch."""
        return list(self.training.get("train_loss", []))

    @property
    def validation_losses(self) -> list[float]:
        """Validation loss per epoch (empty without a validation split)."""
        return list(self.training.get("validation_loss", []))

    def actions_from_output(self, output: th.Tensor, deterministic: bool = True) -> np.ndarray:
        """
        :param output: network output for a batch (scaled actions or logits)
        :param deterministic: for Discrete actions, ``False`` samples from the softmax instead of taking the argmax
        :return: actions in the env's action space
        """
        if isinstance(self.action_space, spaces.Box):
            low, high = self.action_space.low, self.action_space.high
            scaled = output.cpu().numpy().reshape((-1, *self.action_space.shape))
            return np.clip(low + (scaled + 1.0) * 0.5 * (high - low), low, high).astype(self.action_space.dtype)
        choice = output.argmax(dim=1) if deterministic else th.distributions.Categorical(logits=output).sample()
        # BCNetwork accepts only Box and Discrete action spaces, so this one is Discrete.
        return choice.cpu().numpy().astype(np.int64) + int(self.action_space.start)  # type: ignore[attr-defined, operator]

    def predict(
        self,
        observation: ObservationBatch,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """
        SB3's ``predict``. Box actions are the regressed mean whatever ``deterministic`` says (an MSE-trained
        network has no spread to sample from); Discrete actions are sampled from the softmax when it is ``False``.

        :param observation: one observation or a batch (images channel-last as the env gives them, or channel-first
            as ``VecTransposeImage`` gives them)
        :param state: unused (the guide is not recurrent)
        :param episode_start: unused
        :param deterministic: see above
        :return: the actions (batched like ``observation``) and ``None``
        """
        observation = to_env_layout(observation, self.observation_space)
        vectorized = is_vectorized_observation(observation, self.observation_space)  # type: ignore[arg-type]
        if not vectorized:
            observation = map_observation(lambda value: np.asarray(value)[None], observation)
        with th.no_grad():
            output = self.network(self.network.obs_to_tensor(observation))
        actions = self.actions_from_output(output, deterministic=deterministic)
        return (actions if vectorized else actions[0]), None

    def metadata(self) -> dict[str, Any]:
        """:return: the JSON-safe description written next to the weights"""
        return {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "observation_space": space_to_json(self.observation_space),
            "action_space": space_to_json(self.action_space),
            "architecture": self.architecture,
            "normalization": {"standardized_keys": self.network.normalized_keys},
            "training": self.training,
        }

    def save(self, path: str | os.PathLike) -> None:
        """
        Write the guide as one torch file holding only tensors and a JSON string, so it loads with
        ``torch.load(path, weights_only=True)`` and cannot run code; the JSON holds a sha256 digest of itself and the
        weights, which :meth:`load` verifies. The file is replaced atomically and gets the permissions of a new file
        under the user's umask (as SB3's ``save``); missing parent folders are created, as SB3's ``save`` does.

        :param path: where to write (conventionally ``guide.pt``)
        :raises ValueError: if the network uses an extractor or activation that a guide file may not name
        """
        metadata = self.metadata()
        for key in _KNOWN_CLASSES:
            known_class(key, self.architecture.get(key), "cannot save the guide")
        state_dict = {name: tensor.detach().cpu() for name, tensor in self.network.state_dict().items()}
        metadata[_DIGEST_KEY] = weights_digest(metadata, state_dict)
        payload = {"metadata": json.dumps(metadata, allow_nan=False), "state_dict": state_dict}
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        # Created by hand, not by tempfile (which makes 0600 files): the kernel applies the user's umask to 0666.
        temporary = os.path.join(directory, f".{os.path.basename(path)}.{secrets.token_hex(8)}.tmp")
        os.close(os.open(temporary, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        try:
            th.save(payload, temporary)
            os.replace(temporary, path)
        except BaseException:
            os.unlink(temporary)
            raise

    @staticmethod
    def _read(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, th.Tensor]]:
        """:return: the metadata and the tensors of a guide file, the digest verified (version 2) or warned about"""
        name = os.fspath(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"{name}: no such BC guide file")
        if os.path.getsize(path) == 0:
            raise ValueError(f"{name} is empty, not an sb3-jsrl BC guide file")
        try:
            payload = th.load(path, map_location="cpu", weights_only=True)
        except pickle.UnpicklingError as error:
            raise ValueError(
                f"{name} holds pickled objects other than tensors, which an sb3-jsrl BC guide file never does "
                f"(refused without running them): {str(error).splitlines()[0]}"
            ) from error
        except Exception as error:  # torch raises IndexError, EOFError, RuntimeError... for bytes that are no torch file
            raise ValueError(
                f"{name} is not an sb3-jsrl BC guide file (not a readable torch file, or truncated): "
                f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
            ) from error
        if not (isinstance(payload, dict) and isinstance(payload.get("metadata"), str) and "state_dict" in payload):
            raise ValueError(f"{name} is not an sb3-jsrl BC guide file (expected the keys 'metadata' and 'state_dict')")
        try:
            metadata = json.loads(payload["metadata"])
        except json.JSONDecodeError as error:
            raise ValueError(f"{name}: the guide file's metadata is not JSON ({error})") from error
        state_dict = payload["state_dict"]
        if not (isinstance(metadata, dict) and isinstance(state_dict, dict)):
            raise ValueError(f"{name}: the guide file's metadata or state_dict is not a mapping")
        if metadata.get("format") != FILE_FORMAT or metadata.get("version") not in (1, FILE_VERSION):
            raise ValueError(
                f"{name} has format {metadata.get('format')!r} version {metadata.get('version')!r}, "
                f"expected {FILE_FORMAT!r} version 1 or {FILE_VERSION}"
            )
        missing = [key for key in _METADATA_KEYS if key not in metadata]
        if missing:
            raise ValueError(f"{name}: the guide file's metadata has no {missing}")
        architecture = metadata["architecture"]
        absent = [key for key in _ARCHITECTURE_KEYS if not isinstance(architecture, dict) or key not in architecture]
        if absent:
            raise ValueError(f"{name}: the guide file's architecture has no {absent}")
        for key in _KNOWN_CLASSES:
            known_class(key, architecture[key], path)
        saved_digest = metadata.pop(_DIGEST_KEY, None)
        if metadata["version"] == 1:
            warnings.warn(f"{name} is a version 1 BC guide file, without a digest: its integrity cannot be checked")
        elif saved_digest != weights_digest(metadata, state_dict):
            raise ValueError(
                f"{name} is corrupted or was modified since it was saved: its sha256 digest does not match its contents"
            )
        return metadata, state_dict

    @classmethod
    def load(cls, path: str | os.PathLike, device: th.device | str = "auto") -> "BCGuide":
        """
        :param path: a file written by :meth:`save`
        :param device: torch device for the network
        :return: the guide, acting exactly as the one saved
        :raises ValueError: if the file is not a BC guide file, is corrupted (its digest does not match), or names a
            class outside the fixed table of known extractors and activations
        :raises FileNotFoundError: if there is no file at ``path``
        """
        metadata, state_dict = cls._read(path)
        architecture = metadata["architecture"]
        check_declared_sizes(architecture, state_dict, path)
        try:
            observation_space = space_from_json(metadata["observation_space"])
            action_space = space_from_json(metadata["action_space"])

            def build() -> BCNetwork:
                return BCNetwork(
                    observation_space,
                    action_space,
                    net_arch=architecture["net_arch"],
                    features_extractor_class=known_class("features_extractor_class", architecture["features_extractor_class"]),
                    features_extractor_kwargs=architecture["features_extractor_kwargs"],
                    activation_fn=known_class("activation_fn", architecture["activation_fn"]),
                    normalized_keys=metadata["normalization"]["standardized_keys"],
                )

            declared = on_meta_device(build)
        except (KeyError, TypeError, ValueError, AttributeError, RuntimeError) as error:
            raise ValueError(f"{os.fspath(path)}: the guide file's metadata does not describe a network: {error}") from error
        what = f"the network its metadata describes (observation space {observation_space}, action space {action_space})"
        check_shapes_match(declared.state_dict(), state_dict, path, what)
        network = build()
        try:
            network.load_state_dict(state_dict)
        except RuntimeError as error:
            raise ValueError(
                f"{os.fspath(path)}: the weights do not fit the network its metadata describes (observation space "
                f"{observation_space}, action space {action_space}): {' '.join(str(error).split())}"
            ) from error
        return cls(network.to(get_device(device)), architecture, metadata.get("training"))
