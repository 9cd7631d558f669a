"""Every action layer by name: the one place that turns a name into a layer and its settings.

``LAYERS`` maps a name to a :class:`LayerEntry` (the settings class, the layer class and the
settings fields the name fixes by default). Every face and trainer looks names up here:
``TrainConfig.action_layer``, ``agents/train_ppo.py --action-layer``, the TorchRL env's
``action_layer``, the BenchMARL benchmark, the policies that replay a trained model. Adding
a layer is one file (its settings and its :class:`~swarm_env.envs.layers.base.ActionLayer`
subclass) and one entry here, or one :func:`register_layer` call.

Settings travel as dicts of fields (``layer_settings``: JSON beside a model, env keyword
arguments of the TorchRL env and BenchMARL tasks). Files written before the registry spelled
two of them as keys of their own, which :func:`layer_settings` still reads:
``residual_scale`` (the residual layers' field) and ``shift_settings`` (the shift layer's
fields).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_env.config import EnvConfig
from swarm_env.envs.layers.base import ActionLayer, LayerSettings
from swarm_env.envs.layers.raw import RawLayer, RawSettings
from swarm_env.envs.layers.residual import ResidualLayer, ResidualSettings
from swarm_env.envs.layers.shift import ShiftLayer, ShiftSettings
from swarm_env.validation import read_json


@dataclass(frozen=True)
class LayerEntry:
    """One registered layer: its settings class, its layer class, and the settings fields
    its name sets unless the caller gives them."""

    settings: type[LayerSettings]
    layer: type[ActionLayer]
    defaults: Mapping[str, Any] = field(default_factory=dict)


LAYERS: dict[str, LayerEntry] = {
    "raw": LayerEntry(RawSettings, RawLayer),
    # the residual layers' trained default: attached UAVs fly the consensus law alone
    "residual": LayerEntry(ResidualSettings, ResidualLayer,
                           {"detach": "auto", "residual_scale": 0.0}),
    "residual-detach": LayerEntry(ResidualSettings, ResidualLayer,
                                  {"detach": "action", "residual_scale": 0.0}),
    "shift": LayerEntry(ShiftSettings, ShiftLayer),
}
"""Layer name -> :class:`LayerEntry` (module docstring), in the order messages list them."""
DEFAULT_ACTION_LAYER = "residual"
"""The layer SB3 training uses unless told otherwise (``TrainConfig.action_layer``)."""


def register_layer(name: str, settings: type[LayerSettings], layer: type[ActionLayer],
                   defaults: Mapping[str, Any] | None = None) -> None:
    """Register ``layer`` (with its ``settings`` class and default fields) as ``name``.

    ValueError if the name is taken or ``settings`` already belongs to another layer class
    (a settings object names its layer: :func:`make_layer`)."""
    if not isinstance(name, str) or not name or name in LAYERS:
        raise ValueError(f"cannot register an action layer as {name!r}: "
                         f"{'taken' if name in LAYERS else 'not a name'}")
    if not (isinstance(layer, type) and issubclass(layer, ActionLayer)) or \
            not (isinstance(settings, type) and issubclass(settings, LayerSettings)):
        raise ValueError("register_layer takes a LayerSettings and an ActionLayer subclass")
    if any(e.settings is settings and e.layer is not layer for e in LAYERS.values()):
        raise ValueError(f"{settings.__name__} already belongs to another layer class")
    LAYERS[name] = LayerEntry(settings, layer, dict(defaults or {}))


def layer_names() -> tuple[str, ...]:
    """The registered layer names, in registry order."""
    return tuple(LAYERS)


def check_layer_name(name: str, owner: str | None = None) -> str:
    """``name`` if registered; ValueError ``<owner>.action_layer must be one of ...``."""
    if not isinstance(name, str) or name not in LAYERS:
        where = f"{owner}.action_layer" if owner else "action_layer"
        raise ValueError(f"{where} must be one of {', '.join(LAYERS)}, got {name!r}")
    return name


def layer_settings(name: str, fields: Mapping[str, Any] | None = None, *,
                   owner: str | None = None, residual_scale: float | None = None,
                   shift_settings: Mapping[str, Any] | None = None) -> LayerSettings:
    """The validated settings of layer ``name``: the registry's defaults, then ``fields``
    (a dict of the settings class's fields). ``residual_scale`` and ``shift_settings`` are
    the older spellings of some of those fields (module docstring): ``residual_scale``
    applies to layers with such a field and is ignored by the others, as it always was.
    ValueError naming ``owner`` for an unknown name, naming the field for a bad one."""
    entry = LAYERS[check_layer_name(name, owner)]
    if fields is not None and not isinstance(fields, Mapping):
        raise ValueError(f"{owner + '.' if owner else ''}layer_settings must be a dict of "
                         f"{entry.settings.__name__} fields, got {fields!r}")
    merged = {**entry.defaults, **legacy_fields(name, residual_scale, shift_settings)}
    merged.update(fields or {})
    return entry.settings.from_json(merged)


def legacy_fields(name: str, residual_scale: float | None = None,
                  shift_settings: Mapping[str, Any] | None = None) -> dict:
    """The settings fields of layer ``name`` that files written before the registry
    spelled as keys of their own: ``residual_scale`` for a layer with that field (others
    ignore it, as they always did) and the fields in ``shift_settings``."""
    settings = LAYERS[check_layer_name(name)].settings
    out = {}
    if residual_scale is not None and "residual_scale" in settings.__dataclass_fields__:
        out["residual_scale"] = residual_scale
    if shift_settings:
        if not isinstance(shift_settings, Mapping):
            raise ValueError(f"{settings.__name__}: expected a JSON object of fields, "
                             f"got {shift_settings!r}")
        out.update(shift_settings)
    return out


def make_layer(config: EnvConfig, layer: ActionLayer | LayerSettings | str = "raw"
               ) -> ActionLayer:
    """The action layer for an env built with ``config``: ``layer`` itself (an
    ActionLayer built for an equal config), the layer of a settings object, or a
    registered name with its default settings."""
    if isinstance(layer, ActionLayer):
        if layer.config != config:
            raise ValueError(f"the {type(layer).__name__} was built for another env config")
        return layer
    if isinstance(layer, str):
        layer = layer_settings(layer)
    for entry in LAYERS.values():
        if type(layer) is entry.settings:
            return entry.layer(config, layer)
    raise ValueError(f"no registered action layer takes {layer!r}: pass an ActionLayer, "
                     f"a registered layer's settings or one of {', '.join(LAYERS)}")


def layer_from_json(path: str | Path) -> LayerSettings:
    """The settings of the layer a model was trained through, from the training JSON
    beside it: ``action_layer`` and ``layer_settings`` of its ``train`` block (or of the
    whole file without one; the training defaults where absent), and the older keys
    ``residual_scale`` and ``shift_settings``. ValueError if unreadable."""
    data = read_json(path, "training config")
    train = data.get("train", data) if isinstance(data, dict) else data
    if not isinstance(train, dict):
        raise ValueError(f"the training config {path} is not a JSON object with a 'train' "
                         f"block")
    return layer_settings(train.get("action_layer", DEFAULT_ACTION_LAYER),
                          train.get("layer_settings"), owner="TrainConfig",
                          residual_scale=train.get("residual_scale"),
                          shift_settings=train.get("shift_settings"))


__all__ = ["DEFAULT_ACTION_LAYER", "LAYERS", "LayerEntry", "check_layer_name",
           "layer_from_json", "layer_names", "layer_settings", "legacy_fields", "make_layer",
           "register_layer"]
