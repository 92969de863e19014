"""Load original Diffusion Policy workspace checkpoints (``.ckpt``) without running code from them.

Diffusion Policy (github:real-stanford/diffusion_policy) saves a training workspace with
``torch.save({'cfg': cfg, 'state_dicts': {...}, 'pickles': {...}}, f, pickle_module=dill)``:

* ``cfg``: the hydra / omegaconf ``DictConfig`` of the run;
* ``state_dicts``: ``model``, ``ema_model`` (when the run used EMA), ``optimizer``, ...;
* ``pickles``: ``dill.dumps`` of a few workspace attributes (``global_step``, ``epoch``,
  ``_output_dir``), stored as byte strings inside the outer pickle.

A pickle can run arbitrary code when it is loaded, so this module never uses an
unrestricted unpickler. :class:`RestrictedUnpickler` resolves only an allow-list of
globals (:data:`ALLOWED_GLOBALS`): torch's tensor rebuild function (wrapped and checked),
``collections.OrderedDict``, a few data builtins, and *stand-ins* for the omegaconf classes a
``DictConfig`` pickles into (``DictConfig``, ``ListConfig``, value nodes, metadata). The
stand-ins only record their pickled state, which is then turned into plain dicts and lists:
omegaconf is not needed, and no omegaconf (or dill) code runs. Any other global (``os.system``,
``builtins.eval``, dill's function and class builders, ...) is refused with a ``ValueError``
that names the file and the global. The ``pickles`` byte strings are decoded with the same
restricted unpickler when that succeeds, and kept as opaque bytes otherwise.

Config values that are still interpolations (``${horizon}``, DP's ``${eval:'...'}``) are
resolved here: node references are looked up in the config, and ``eval`` expressions are
evaluated by a small arithmetic / boolean / conditional evaluator over Python's ``ast``
(never ``eval``). Other resolvers (``${now:...}``, ``${oc.env:...}``) are not evaluated; a
value that needs one is an error.

Supported policies (epsilon prediction, a DDPM or DDIM noise scheduler, ``obs_as_global_cond=True``):

* ``DiffusionUnetLowdimPolicy`` (the PushT-keypoints / low-dim recipe) becomes a
  :class:`DPLowdimPolicy`, a :class:`~fpg_gym.policies.native.LowdimDiffusionPolicy` with DP's
  action indexing and DP's final-block GroupNorm;
* ``DiffusionUnetImagePolicy`` (``MultiImageObsEncoder``, GroupNorm ResNet-18) and
  ``DiffusionUnetHybridImagePolicy`` (robomimic's ``VisualCore``) become a :class:`DPImagePolicy`
  that encodes observations exactly as DP does in eval (see ``docs/checkpoints_dp.md``).

Before torch reads anything, :func:`check_zip_entries` refuses compressed or oversized zip entries.
"""

from __future__ import annotations

import _compat_pickle
import ast
import io
import logging
import operator
import pickle
import re
import struct
import types
import zipfile
from collections import OrderedDict
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from fpg_gym.policies.adapter import DiffusionPolicyAdapter, ObsHistory, make_scheduler
from fpg_gym.policies.loaders.lerobot import center_crop_box, resnet18_feature_shape, resnet18_trunk
from fpg_gym.policies.native import LowdimDiffusionPolicy, LowdimPolicyConfig
from fpg_gym.policies.unet1d import ConditionalUnet1D, UNet1DConfig

logger = logging.getLogger(__name__)

DP_LOWDIM_POLICY = "diffusion_policy.policy.diffusion_unet_lowdim_policy.DiffusionUnetLowdimPolicy"
DP_IMAGE_POLICY = "diffusion_policy.policy.diffusion_unet_image_policy.DiffusionUnetImagePolicy"
DP_HYBRID_POLICY = "diffusion_policy.policy.diffusion_unet_hybrid_image_policy.DiffusionUnetHybridImagePolicy"
DP_OBS_ENCODER = "diffusion_policy.model.vision.multi_image_obs_encoder.MultiImageObsEncoder"
DP_GET_RESNET = "diffusion_policy.model.vision.model_getter.get_resnet"
#: the policies this loader builds
DP_SUPPORTED_POLICIES = (DP_LOWDIM_POLICY, DP_IMAGE_POLICY, DP_HYBRID_POLICY)
DP_UNET = "diffusion_policy.model.diffusion.conditional_unet1d.ConditionalUnet1D"
DDPM_TARGETS = ("diffusers.schedulers.scheduling_ddpm.DDPMScheduler", "diffusers.DDPMScheduler")
DDIM_TARGETS = ("diffusers.schedulers.scheduling_ddim.DDIMScheduler", "diffusers.DDIMScheduler")
#: Diffusion Policy policies this loader knows of but does not support (yet).
DP_UNSUPPORTED_POLICIES = {
    "diffusion_policy.policy.diffusion_transformer_lowdim_policy.DiffusionTransformerLowdimPolicy":
        "the transformer low-dim policy",
    "diffusion_policy.policy.diffusion_transformer_hybrid_image_policy.DiffusionTransformerHybridImagePolicy":
        "the transformer image policy",
    "diffusion_policy.policy.diffusion_unet_video_policy.DiffusionUnetVideoPolicy": "the video policy",
}

# ---------------------------------------------------------------------------------------------
# restricted unpickling
# ---------------------------------------------------------------------------------------------


class UnsafeCheckpointError(ValueError):
    """The checkpoint's pickle asks for a global that is not on the allow-list."""


class _OmegaStandIn:
    """Records the pickled state of an omegaconf object (no omegaconf code runs)."""

    omega_class: str = ""
    state: dict | None = None

    def __setstate__(self, state: Any) -> None:
        if not isinstance(state, dict):
            raise pickle.UnpicklingError(f"{self.omega_class}: expected a dict as pickled state, got {type(state)}")
        self.state = state

    def __repr__(self) -> str:
        return f"<stand-in for {self.omega_class}>"


class _DictConfigStandIn(_OmegaStandIn):
    omega_class = "omegaconf.dictconfig.DictConfig"


class _ListConfigStandIn(_OmegaStandIn):
    omega_class = "omegaconf.listconfig.ListConfig"


class _NodeStandIn(_OmegaStandIn):
    omega_class = "omegaconf.nodes.ValueNode"


class _MetadataStandIn(_OmegaStandIn):
    omega_class = "omegaconf.base.Metadata"


def _stand_in(base: type, name: str) -> type:
    return type(f"_{name.rsplit('.', 1)[-1]}StandIn", (base,), {"omega_class": name})


class _TypeRef:
    """Inert placeholder for a typing construct referenced by omegaconf metadata (``typing.Any``)."""

    def __init__(self, name: str):
        self.name = name

    def __repr__(self) -> str:
        return self.name


_DILL_TYPES: dict[str, type] = {
    t.__name__: t for t in (dict, list, tuple, set, frozenset, str, bytes, int, float, bool, complex)
}
_DILL_TYPES["NoneType"] = type(None)


def _dill_load_type(name: Any) -> type:
    """Stand-in for ``dill._dill._load_type``: only plain data types."""
    if name not in _DILL_TYPES:
        raise UnsafeCheckpointError(f"refusing dill type {name!r}")
    return _DILL_TYPES[name]


def _codecs_encode(text: Any, encoding: Any = "utf-8") -> bytes:
    """Stand-in for ``_codecs.encode`` (pickle protocol 2 writes ``bytes`` this way)."""
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise UnsafeCheckpointError(f"refusing _codecs.encode of {type(text).__name__} with encoding {encoding!r}")
    return text.encode("latin1")


def _plain_defaultdict(*args: Any) -> dict:
    """``collections.defaultdict`` rebuilt as a plain dict (its factory is never called)."""
    return {}


def _bytes(*args: Any) -> bytes:
    """``bytes`` from pickled data only (``bytes(n)`` would allocate ``n`` bytes)."""
    if args and not isinstance(args[0], (str, bytes, list, tuple)):
        raise UnsafeCheckpointError(f"refusing bytes() of a {type(args[0]).__name__}")
    return bytes(*args)


def _rebuild_tensor(storage: Any, storage_offset: Any, size: Any, stride: Any, requires_grad: Any = False,
                    backward_hooks: Any = None, metadata: Any = None) -> torch.Tensor:
    """Checked ``torch._utils._rebuild_tensor_v2``: a storage, ints; no hooks; never requires grad."""
    if not isinstance(storage, (torch.TypedStorage, torch.UntypedStorage)):
        raise UnsafeCheckpointError(f"tensor rebuild with a {type(storage).__name__} instead of a storage")
    ints_ok = isinstance(storage_offset, int) and all(
        isinstance(seq, (tuple, list, torch.Size)) and all(isinstance(v, int) for v in seq) for seq in (size, stride)
    )
    if not ints_ok:
        raise UnsafeCheckpointError("tensor rebuild with non-integer offset, size or stride")
    if backward_hooks:
        raise UnsafeCheckpointError("tensor with backward hooks")
    flags_ok = isinstance(metadata, dict) and all(isinstance(v, bool) for v in metadata.values())
    if metadata is not None and not flags_ok:
        raise UnsafeCheckpointError("tensor with unexpected metadata")
    return torch._utils._rebuild_tensor_v2(storage, storage_offset, tuple(size), tuple(stride), False,
                                           OrderedDict(), metadata or None)


def _rebuild_parameter(data: Any, requires_grad: Any = False, backward_hooks: Any = None) -> torch.Tensor:
    """``torch._utils._rebuild_parameter`` as a plain tensor."""
    if not isinstance(data, torch.Tensor) or backward_hooks:
        raise UnsafeCheckpointError("parameter rebuild from something other than a plain tensor")
    return data


_OMEGA_NODES = ("AnyNode", "StringNode", "IntegerNode", "FloatNode", "BooleanNode", "BytesNode", "PathNode",
                "ValueNode")

#: ``(module, name) -> object`` for every global a checkpoint may reference.
ALLOWED_GLOBALS: dict[tuple[str, str], Any] = {
    ("collections", "OrderedDict"): OrderedDict,
    ("collections", "defaultdict"): _plain_defaultdict,
    ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor,
    ("torch._utils", "_rebuild_parameter"): _rebuild_parameter,
    ("torch", "Size"): torch.Size,
    ("_codecs", "encode"): _codecs_encode,
    ("dill._dill", "_load_type"): _dill_load_type,
    ("omegaconf.dictconfig", "DictConfig"): _DictConfigStandIn,
    ("omegaconf.listconfig", "ListConfig"): _ListConfigStandIn,
    ("omegaconf.base", "Metadata"): _stand_in(_MetadataStandIn, "omegaconf.base.Metadata"),
    ("omegaconf.base", "ContainerMetadata"): _stand_in(_MetadataStandIn, "omegaconf.base.ContainerMetadata"),
    **{("omegaconf.nodes", n): _stand_in(_NodeStandIn, f"omegaconf.nodes.{n}") for n in _OMEGA_NODES},
    **{("typing", n): _TypeRef(f"typing.{n}") for n in ("Any", "Dict", "List", "Tuple", "Optional", "Union")},
    **{("builtins", t.__name__): t for t in (dict, list, tuple, set, frozenset, str, int, float, bool, complex,
                                              slice)},
    ("builtins", "bytes"): _bytes,
}


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` that resolves only :data:`ALLOWED_GLOBALS` (and torch dtypes).

    ``source`` names the file in error messages (subclasses set it, see :func:`restricted_pickle_module`).
    """

    source: str = "<checkpoint>"

    def find_class(self, module: str, name: str) -> Any:
        # protocol <= 2 pickles name Python 2 globals (``__builtin__.long`` for ``int``): map them as pickle does
        key = _compat_pickle.NAME_MAPPING.get((module, name))
        if key is None:
            key = (_compat_pickle.IMPORT_MAPPING.get(module, module), name)
        module, name = key
        if key in ALLOWED_GLOBALS:
            return ALLOWED_GLOBALS[key]
        if module == "torch" and isinstance(getattr(torch, name, None), torch.dtype):
            return getattr(torch, name)
        raise UnsafeCheckpointError(
            f"{self.source}: refusing to unpickle global '{module}.{name}' (not on the allow-list; "
            f"loading a Diffusion Policy checkpoint never runs code from it)"
        )


def restricted_pickle_module(source: str) -> types.ModuleType:
    """A module object for ``torch.load(pickle_module=...)`` whose unpickler is restricted."""

    class _Unpickler(RestrictedUnpickler):
        pass

    _Unpickler.source = source
    module = types.ModuleType("fpg_gym_restricted_pickle")
    module.Unpickler = _Unpickler  # type: ignore[attr-defined]
    module.load = lambda file, **kw: _Unpickler(file, **kw).load()  # type: ignore[attr-defined]
    module.loads = lambda data, **kw: _Unpickler(io.BytesIO(data), **kw).load()  # type: ignore[attr-defined]
    module.UnpicklingError = pickle.UnpicklingError  # type: ignore[attr-defined]
    return module


def _with_source(err: UnsafeCheckpointError, source: str) -> UnsafeCheckpointError:
    """The same refusal, with the file named (the stand-in functions do not know it)."""
    text = str(err)
    return err if text.startswith(f"{source}:") else UnsafeCheckpointError(f"{source}: {text}")


def restricted_loads(data: bytes, source: str = "<bytes>") -> Any:
    """Unpickle ``data`` with :class:`RestrictedUnpickler` (no persistent ids, i.e. no tensors)."""
    try:
        return restricted_pickle_module(source).loads(data)
    except UnsafeCheckpointError as err:
        raise _with_source(err, source) from None


# ---------------------------------------------------------------------------------------------
# omegaconf stand-ins -> plain containers
# ---------------------------------------------------------------------------------------------


def _to_plain(obj: Any, source: str, depth: int = 0) -> Any:
    """Turn stand-ins (and containers of them) into plain dicts, lists and values."""
    if depth > 200:
        raise ValueError(f"{source}: cfg is nested too deeply")
    if isinstance(obj, _DictConfigStandIn | _ListConfigStandIn):
        state = obj.state or {}
        content = state.get("_content")
        if content is None or isinstance(content, str):  # None config, '???' or a whole-node interpolation
            return content
        if isinstance(obj, _DictConfigStandIn) and isinstance(content, dict):
            return {k: _to_plain(v, source, depth + 1) for k, v in content.items()}
        if isinstance(obj, _ListConfigStandIn) and isinstance(content, list):
            return [_to_plain(v, source, depth + 1) for v in content]
        raise ValueError(f"{source}: cfg has an {obj.omega_class} with content of type {type(content).__name__}")
    if isinstance(obj, _NodeStandIn):
        return _to_plain((obj.state or {}).get("_val"), source, depth + 1)
    if isinstance(obj, _MetadataStandIn | _TypeRef):
        raise ValueError(f"{source}: cfg has omegaconf metadata where a value was expected")
    if isinstance(obj, dict):
        return {k: _to_plain(v, source, depth + 1) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_to_plain(v, source, depth + 1) for v in obj]
    return obj


# ---------------------------------------------------------------------------------------------
# interpolations and DP's ${eval:...} resolver, without eval
# ---------------------------------------------------------------------------------------------

_BIN_OPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
    ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod, ast.Pow: operator.pow,
}
_CMP_OPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
    ast.Gt: operator.gt, ast.GtE: operator.ge,
}
_NUMBER = (int, float, bool)


def safe_eval(expression: str) -> Any:
    """Evaluate the arithmetic / boolean / conditional expressions DP's ``${eval:...}`` configs use.

    Allowed: numbers, strings, ``None``/``True``/``False``, ``+ - * / // % **`` on numbers
    (``+`` also on short strings), comparisons, ``and``/``or``/``not``, ``x if c else y``, and
    list/tuple literals. Names, calls, attributes and subscripts are refused.
    """
    try:
        tree = ast.parse(expression.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"cannot parse expression {expression!r}: {err.msg}") from None
    return _eval_node(tree.body, expression)


def _eval_node(node: ast.AST, expression: str) -> Any:
    def refuse(what: str) -> ValueError:
        return ValueError(f"unsupported {what} in expression {expression!r} (only arithmetic, comparisons, "
                          f"and/or/not and if-else are evaluated)")

    if isinstance(node, ast.Constant):
        if node.value is None or isinstance(node.value, (*_NUMBER, str)):
            return node.value
        raise refuse(f"constant {node.value!r}")
    if isinstance(node, ast.UnaryOp):
        value = _eval_node(node.operand, expression)
        if isinstance(node.op, ast.Not):
            return not value
        if isinstance(node.op, ast.USub | ast.UAdd) and isinstance(value, _NUMBER):
            return -value if isinstance(node.op, ast.USub) else +value
        raise refuse("unary operation")
    if isinstance(node, ast.BinOp):
        op = _BIN_OPS.get(type(node.op))
        left, right = _eval_node(node.left, expression), _eval_node(node.right, expression)
        if op is None:
            raise refuse(f"operator {type(node.op).__name__}")
        if isinstance(left, _NUMBER) and isinstance(right, _NUMBER):
            if isinstance(node.op, ast.Pow) and (abs(right) > 64 or abs(left) > 1e6):
                raise refuse("large power")
            return op(left, right)
        if isinstance(node.op, ast.Add) and isinstance(left, str) and isinstance(right, str) \
                and len(left) + len(right) <= 10_000:
            return left + right
        raise refuse(f"{type(node.op).__name__} on {type(left).__name__} and {type(right).__name__}")
    if isinstance(node, ast.BoolOp):
        result = None
        for operand in node.values:
            result = _eval_node(operand, expression)
            if isinstance(node.op, ast.And) and not result:
                return result
            if isinstance(node.op, ast.Or) and result:
                return result
        return result
    if isinstance(node, ast.Compare):
        left = _eval_node(node.left, expression)
        for cmp, right_node in zip(node.ops, node.comparators, strict=True):
            right = _eval_node(right_node, expression)
            op = _CMP_OPS.get(type(cmp))
            if op is None:
                raise refuse(f"comparison {type(cmp).__name__}")
            if not op(left, right):
                return False
            left = right
        return True
    if isinstance(node, ast.IfExp):
        return _eval_node(node.body if _eval_node(node.test, expression) else node.orelse, expression)
    if isinstance(node, ast.Tuple | ast.List):
        return [_eval_node(e, expression) for e in node.elts]
    raise refuse(type(node).__name__)


_RESOLVER_CALL = re.compile(r"\s*([A-Za-z_][\w.\-]*)\s*:(.*)\Z", re.S)
_MISSING = object()


class ConfigView:
    """Read-only access to a plain DP config with interpolations resolved on demand."""

    def __init__(self, root: Mapping, source: str):
        self.root = root
        self.source = source

    def get(self, dotted: str, default: Any = _MISSING) -> Any:
        """The resolved value at ``a.b.c`` (``default`` if a key is absent; an error if none is given)."""
        path = dotted.split(".")
        try:
            raw = self._lookup(path)
        except KeyError:
            if default is _MISSING:
                raise ValueError(f"{self.source}: cfg has no key {dotted!r}") from None
            return default
        return self._resolve(raw, path, 0)

    def _lookup(self, path: list[str]) -> Any:
        node: Any = self.root
        for i, key in enumerate(path):
            if isinstance(node, str) and "${" in node:
                node = self._resolve(node, path[:i], 0)
            if isinstance(node, Mapping) and key in node:
                node = node[key]
            elif isinstance(node, list) and key.isdigit() and int(key) < len(node):
                node = node[int(key)]
            else:
                raise KeyError(".".join(path))
        return node

    def _resolve(self, value: Any, path: list[str], depth: int) -> Any:
        if depth > 32:
            raise ValueError(f"{self.source}: cfg interpolation at {'.'.join(path)!r} nests too deeply (a cycle?)")
        if isinstance(value, list):
            return [self._resolve(v, [*path, str(i)], depth + 1) for i, v in enumerate(value)]
        if not isinstance(value, str) or "${" not in value:
            return value
        pieces = self._split(value, path)
        if len(pieces) == 1 and isinstance(pieces[0], tuple):
            return self._interpolate(pieces[0][0], path, depth)
        return "".join(p if isinstance(p, str) else str(self._interpolate(p[0], path, depth)) for p in pieces)

    def _split(self, text: str, path: list[str]) -> list[str | tuple[str]]:
        pieces: list[str | tuple[str]] = []
        literal, i = [], 0
        while i < len(text):
            if text.startswith("\\${", i):
                literal.append("${")
                i += 3
            elif text.startswith("${", i):
                level, j = 1, i + 2
                while j < len(text) and level:
                    level += {"{": 1, "}": -1}.get(text[j], 0)
                    j += 1
                if level:
                    raise ValueError(f"{self.source}: unbalanced interpolation {text!r} at {'.'.join(path)!r}")
                if literal:
                    pieces.append("".join(literal))
                    literal = []
                pieces.append((text[i + 2: j - 1],))
                i = j
            else:
                literal.append(text[i])
                i += 1
        if literal:
            pieces.append("".join(literal))
        return pieces

    def _interpolate(self, inner: str, path: list[str], depth: int) -> Any:
        where = ".".join(path)
        call = _RESOLVER_CALL.match(inner)
        if call is None:  # a node reference: absolute, or relative with leading dots
            ref = inner.strip()
            if ref.startswith("."):
                dots = len(ref) - len(ref.lstrip("."))
                target = path[: max(len(path) - dots, 0)] + ref[dots:].split(".")
            else:
                target = ref.split(".")
            try:
                raw = self._lookup(target)
            except KeyError:
                raise ValueError(f"{self.source}: cfg interpolation ${{{inner}}} at {where!r} refers to a missing "
                                 f"key") from None
            return self._resolve(raw, target, depth + 1)
        name, args = call.group(1), call.group(2).strip()
        if name != "eval":
            raise ValueError(f"{self.source}: cfg value at {where!r} needs the resolver '{name}' "
                             f"(${{{inner}}}); only node references and 'eval' are resolved")
        if len(args) >= 2 and args[0] == args[-1] and args[0] in "'\"":
            args = args[1:-1]
        expression = self._resolve(args, path, depth + 1)
        try:
            return safe_eval(str(expression))
        except ValueError as err:
            raise ValueError(f"{self.source}: cfg value at {where!r}: {err}") from None


# ---------------------------------------------------------------------------------------------
# reading a checkpoint
# ---------------------------------------------------------------------------------------------


_LOCAL_HEADER = struct.Struct("<4sHHHHHIIIHH")  # a zip local file header (30 bytes)


def check_zip_entries(path: Path, infos: list[zipfile.ZipInfo]) -> None:
    """Refuse a zip whose entries ``torch.load`` would inflate or over-allocate, before reading any entry.

    ``torch.save`` writes every entry *stored* (uncompressed), so an entry's size can never exceed
    the file's. A compressed entry (deflate, ...) is refused: a small file could inflate to gigabytes
    (a zip bomb) and torch would allocate the inflated size before any check of the pickle runs.
    Checked from the central directory and each entry's local header (a 30-byte read each): the
    compression method is ``ZIP_STORED`` in both, the sizes agree, each entry lies inside the file,
    and all entries together are no larger than the file (overlapping entries cannot multiply it).
    """
    source = str(path)
    total = path.stat().st_size
    summed = 0
    with path.open("rb") as handle:
        for info in infos:
            if info.compress_type != zipfile.ZIP_STORED:
                raise ValueError(f"{source}: zip entry {info.filename!r} is compressed (method "
                                 f"{info.compress_type}); torch.save writes stored entries only, refusing a "
                                 f"compressed checkpoint before inflating it")
            if info.file_size != info.compress_size or info.file_size > total:
                raise ValueError(f"{source}: zip entry {info.filename!r} claims {info.file_size} bytes "
                                 f"({info.compress_size} stored) in a {total}-byte file; refusing")
            handle.seek(info.header_offset)
            header = handle.read(_LOCAL_HEADER.size)
            if len(header) != _LOCAL_HEADER.size or header[:4] != b"PK\x03\x04":
                raise ValueError(f"{source}: zip entry {info.filename!r} has no local header at offset "
                                 f"{info.header_offset}")
            fields = _LOCAL_HEADER.unpack(header)
            method, name_len, extra_len = fields[3], fields[9], fields[10]
            if method != zipfile.ZIP_STORED:
                raise ValueError(f"{source}: zip entry {info.filename!r} is compressed in its local header "
                                 f"(method {method}); refusing")
            end = info.header_offset + _LOCAL_HEADER.size + name_len + extra_len + info.file_size
            if end > total:
                raise ValueError(f"{source}: zip entry {info.filename!r} ends at byte {end}, past the end of "
                                 f"the {total}-byte file")
            summed += info.file_size
    if summed > total:
        raise ValueError(f"{source}: zip entries add up to {summed} bytes in a {total}-byte file (overlapping "
                         f"entries); refusing")


def read_dp_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a DP workspace checkpoint safely.

    Returns ``{'cfg': plain dict (interpolations unresolved), 'state_dicts': {...}, 'pickles': {...}}``;
    each ``pickles`` value is decoded with the restricted unpickler where possible, else left as
    bytes. Raises ``ValueError`` (naming the file) for a missing, truncated or foreign file, and
    :class:`UnsafeCheckpointError` for a pickle that references a global off the allow-list.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ValueError(f"{source}: no such checkpoint file")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{source}: not a torch zip checkpoint (truncated, or not written by torch.save "
                         f"with the zip format every Diffusion Policy checkpoint uses)")
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
    except (zipfile.BadZipFile, OSError) as err:
        raise ValueError(f"{source}: unreadable zip archive: {err}") from err
    names = [info.filename for info in infos]
    if any(n.endswith("constants.pkl") or "/code/" in n for n in names):
        raise ValueError(f"{source}: a TorchScript archive, not a Diffusion Policy workspace checkpoint "
                         f"(refusing: loading TorchScript runs its code)")
    if sum(n.endswith("/data.pkl") or n == "data.pkl" for n in names) != 1:
        raise ValueError(f"{source}: not a torch checkpoint (expected one data.pkl in the archive)")
    check_zip_entries(path, infos)  # before torch reads (and would inflate) any entry
    try:
        payload = torch.load(path, map_location="cpu", pickle_module=restricted_pickle_module(source),
                             weights_only=False, mmap=False)
    except UnsafeCheckpointError as err:
        raise _with_source(err, source) from None
    except Exception as err:  # torch raises RuntimeError, pickle errors, EOFError, ... on a damaged file
        raise ValueError(f"{source}: cannot read the checkpoint ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or "cfg" not in payload or not isinstance(payload.get("state_dicts"), dict):
        found = sorted(map(str, payload)) if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(f"{source}: not a Diffusion Policy workspace checkpoint: expected a dict with 'cfg', "
                         f"'state_dicts' and 'pickles', found {found}")
    cfg = _to_plain(payload["cfg"], source)
    if not isinstance(cfg, dict):
        raise ValueError(f"{source}: cfg is a {type(cfg).__name__}, expected a mapping")
    pickles: dict[str, Any] = {}
    for key, blob in (payload.get("pickles") or {}).items():
        pickles[key] = blob
        if isinstance(blob, bytes):
            try:
                pickles[key] = _to_plain(restricted_loads(blob, f"{source}: pickles[{key!r}]"), source)
            except Exception as err:  # noqa: BLE001 - opaque entries are fine, they are never needed
                logger.debug("%s: keeping pickles[%r] opaque (%s)", source, key, err)
    return {"cfg": cfg, "state_dicts": payload["state_dicts"], "pickles": pickles}


# ---------------------------------------------------------------------------------------------
# the policy
# ---------------------------------------------------------------------------------------------


class DPLowdimPolicy(LowdimDiffusionPolicy):
    """A Diffusion Policy ``DiffusionUnetLowdimPolicy`` (global obs conditioning) as an adapter.

    Same network, normalisers and condition as :class:`LowdimDiffusionPolicy`, plus what DP does
    differently:

    * :attr:`action_start` follows DP: ``n_obs_steps - 1`` with ``oa_step_convention=True``,
      ``n_obs_steps`` without it, plus ``n_latency_steps`` (DP's env runner drops those).

    Extra attributes: ``source`` (the file), ``weights`` (``'ema_model'`` or ``'model'``),
    ``num_inference_steps`` and ``dp_scheduler`` (``'ddpm'`` / ``'ddim'``, what DP sampled with),
    ``dp_config`` (the plain config) and ``dp_pickles`` (decoded ``pickles``, e.g. ``epoch``).
    """

    def __init__(self, config: LowdimPolicyConfig, *, action_start: int, num_inference_steps: int,
                 dp_scheduler: str = "ddpm", source: str = "", weights: str = "ema_model",
                 dp_config: dict | None = None, dp_pickles: dict | None = None):
        super().__init__(config)
        self._action_start = int(action_start)
        self.num_inference_steps = int(num_inference_steps)
        self.dp_scheduler = dp_scheduler
        self.source = source
        self.weights = weights
        self.dp_config = dp_config or {}
        self.dp_pickles = dp_pickles or {}

    @property
    def action_start(self) -> int:
        return self._action_start

    def sampler_defaults(self) -> dict[str, Any]:
        """``FPGConfig`` settings that reproduce DP's own sampler: ``num_inference_steps`` and ``scheduler``."""
        return {"num_inference_steps": self.num_inference_steps, "scheduler": self.dp_scheduler}

    def save(self, path: str | Path) -> Path:
        """Save as a native ``lowdim`` checkpoint (only where that format represents the policy exactly)."""
        if self.action_start != self.n_obs_steps - 1:
            raise ValueError(
                f"{self.source}: this DP policy (action_start={self.action_start}) cannot be saved as a native "
                f"'lowdim' checkpoint, which assumes action_start = n_obs_steps - 1"
            )
        return super().save(path)


_POLICY_KEYS = {"_target_", "model", "noise_scheduler", "horizon", "obs_dim", "action_dim", "n_action_steps",
                "n_obs_steps", "num_inference_steps", "obs_as_local_cond", "obs_as_global_cond",
                "pred_action_steps_only", "oa_step_convention"}
_UNET_KEYS = {"_target_", "input_dim", "local_cond_dim", "global_cond_dim", "diffusion_step_embed_dim",
              "down_dims", "kernel_size", "n_groups", "cond_predict_scale"}
_DP_SCHEDULER_KEYS = ("num_train_timesteps", "beta_start", "beta_end", "beta_schedule", "variance_type",
                      "clip_sample", "clip_sample_range", "prediction_type")


def _scheduler_settings(cfg: ConfigView) -> tuple[dict, str]:
    source = cfg.source
    sched = _mapping(cfg, "policy.noise_scheduler")
    target = cfg.get("policy.noise_scheduler._target_", None)
    if target in DDPM_TARGETS:
        kind, extra = "ddpm", {}
    elif target in DDIM_TARGETS:
        kind, extra = "ddim", {"set_alpha_to_one": True, "steps_offset": 0}
    else:
        raise ValueError(f"{source}: unsupported noise scheduler {target!r}; expected diffusers' DDPMScheduler "
                         f"or DDIMScheduler")
    unknown = set(sched) - {"_target_", *_DP_SCHEDULER_KEYS, *extra}
    if unknown:
        raise ValueError(f"{source}: unsupported noise scheduler settings {sorted(unknown)} "
                         f"(supported: {sorted(_DP_SCHEDULER_KEYS + tuple(extra))})")
    for key, want in extra.items():
        got = cfg.get(f"policy.noise_scheduler.{key}", want)
        if got != want:
            raise ValueError(f"{source}: DDIMScheduler with {key}={got!r} is not supported (only {key}={want!r}, "
                             f"what fpg-gym's DDIM sampler uses)")
    settings = {k: cfg.get(f"policy.noise_scheduler.{k}") for k in _DP_SCHEDULER_KEYS if k in sched}
    prediction = settings.get("prediction_type", "epsilon")
    if prediction != "epsilon":
        raise ValueError(f"{source}: prediction_type {prediction!r} is not supported; FPG needs an epsilon-"
                         f"prediction policy")
    return settings, kind


def _mapping(cfg: ConfigView, dotted: str) -> Mapping:
    value = cfg.get(dotted)
    if not isinstance(value, Mapping):
        raise ValueError(f"{cfg.source}: cfg {dotted} must be a mapping, got {type(value).__name__}")
    return value


def _require(cfg: ConfigView, dotted: str, kind: type | tuple[type, ...]) -> Any:
    value = cfg.get(dotted)
    if (isinstance(value, bool) and kind is int) or not isinstance(value, kind):
        raise ValueError(f"{cfg.source}: cfg {dotted} = {value!r} should be {getattr(kind, '__name__', kind)}")
    return value


def build_dp_lowdim_policy(cfg: ConfigView, pickles: Mapping | None = None) -> DPLowdimPolicy:
    """Build (untrained) :class:`DPLowdimPolicy` from a DP ``DiffusionUnetLowdimPolicy`` config."""
    source = cfg.source
    target = cfg.get("policy._target_", None)
    if target != DP_LOWDIM_POLICY:
        supported = ", ".join(DP_SUPPORTED_POLICIES)
        what = DP_UNSUPPORTED_POLICIES.get(target)
        if what:
            raise ValueError(f"{source}: policy {target!r} ({what}) is not supported; supported: {supported}")
        raise ValueError(f"{source}: unknown policy _target_ {target!r}; supported: {supported}")
    policy_cfg = _mapping(cfg, "policy")
    unknown = set(policy_cfg) - _POLICY_KEYS
    if unknown:
        raise ValueError(f"{source}: unsupported policy settings {sorted(unknown)} (DP passes them to "
                         f"scheduler.step; fpg-gym's sampler would ignore them)")
    if cfg.get("policy.obs_as_local_cond", False):
        raise ValueError(f"{source}: obs_as_local_cond=True is not supported (only obs_as_global_cond=True)")
    if not cfg.get("policy.obs_as_global_cond", False):
        raise ValueError(f"{source}: obs_as_global_cond=False (observations by inpainting) is not supported; "
                         f"only obs_as_global_cond=True")
    if cfg.get("policy.pred_action_steps_only", False):
        raise ValueError(f"{source}: pred_action_steps_only=True is not supported (the chunk must cover the "
                         f"whole horizon)")
    model_target = cfg.get("policy.model._target_", None)
    if model_target != DP_UNET:
        raise ValueError(f"{source}: unsupported noise network {model_target!r}; expected {DP_UNET}")
    unknown = set(_mapping(cfg, "policy.model")) - _UNET_KEYS
    if unknown:
        raise ValueError(f"{source}: unsupported ConditionalUnet1D settings {sorted(unknown)}")

    horizon = _require(cfg, "policy.horizon", int)
    obs_dim = _require(cfg, "policy.obs_dim", int)
    action_dim = _require(cfg, "policy.action_dim", int)
    n_obs_steps = _require(cfg, "policy.n_obs_steps", int)
    n_action_steps = _require(cfg, "policy.n_action_steps", int)
    input_dim = _require(cfg, "policy.model.input_dim", int)
    global_cond_dim = cfg.get("policy.model.global_cond_dim", None)
    local_cond_dim = cfg.get("policy.model.local_cond_dim", None)
    for name, value in (("horizon", horizon), ("obs_dim", obs_dim), ("action_dim", action_dim),
                        ("n_obs_steps", n_obs_steps), ("n_action_steps", n_action_steps)):
        if value < 1:
            raise ValueError(f"{source}: cfg policy.{name} = {value} should be >= 1")
    if input_dim != action_dim:
        raise ValueError(f"{source}: policy.model.input_dim={input_dim} differs from action_dim={action_dim}")
    if global_cond_dim != obs_dim * n_obs_steps:
        raise ValueError(f"{source}: policy.model.global_cond_dim={global_cond_dim!r}, expected obs_dim * "
                         f"n_obs_steps = {obs_dim * n_obs_steps}")
    if local_cond_dim is not None:
        raise ValueError(f"{source}: policy.model.local_cond_dim={local_cond_dim!r} is not supported")
    down_dims = cfg.get("policy.model.down_dims", [256, 512, 1024])
    if not isinstance(down_dims, list) or not down_dims or not all(isinstance(d, int) for d in down_dims):
        raise ValueError(f"{source}: policy.model.down_dims={down_dims!r} should be a list of ints")
    unet = {
        "diffusion_step_embed_dim": cfg.get("policy.model.diffusion_step_embed_dim", 256),
        "down_dims": down_dims,
        "kernel_size": cfg.get("policy.model.kernel_size", 3),  # DP's defaults
        "n_groups": cfg.get("policy.model.n_groups", 8),
        "cond_predict_scale": bool(cfg.get("policy.model.cond_predict_scale", False)),
    }
    factor = 2 ** (len(down_dims) - 1)
    if horizon % factor != 0:
        raise ValueError(f"{source}: horizon {horizon} is not divisible by {factor} (len(down_dims) = "
                         f"{len(down_dims)}); DP's U-Net cannot run it either")
    if down_dims[0] % 8 != 0:
        raise ValueError(f"{source}: down_dims[0]={down_dims[0]} must be divisible by 8 (DP's final GroupNorm)")
    scheduler, kind = _scheduler_settings(cfg)
    num_inference_steps = cfg.get("policy.num_inference_steps", None)
    if num_inference_steps is None:  # DP's default: as many as training steps
        num_inference_steps = scheduler.get("num_train_timesteps", 1000)
    latency = cfg.get("n_latency_steps", 0)
    if not isinstance(latency, int) or not 0 <= latency < n_action_steps:
        raise ValueError(f"{source}: n_latency_steps={latency!r} should be an int in [0, n_action_steps)")
    start = n_obs_steps - 1 if cfg.get("policy.oa_step_convention", False) else n_obs_steps
    start += latency
    if start + n_action_steps - latency > horizon:
        raise ValueError(f"{source}: actions {start}..{start + n_action_steps - latency} do not fit the horizon "
                         f"{horizon}")
    config = LowdimPolicyConfig(
        horizon=horizon, action_dim=action_dim, obs_dim=obs_dim, n_obs_steps=n_obs_steps,
        n_action_steps=n_action_steps - latency, obs_key="obs", unet=unet, scheduler=scheduler,
    )
    try:
        return DPLowdimPolicy(config, action_start=start, num_inference_steps=int(num_inference_steps),
                              dp_scheduler=kind, source=source, dp_config=dict(cfg.root),
                              dp_pickles=dict(pickles or {}))
    except (ValueError, TypeError) as err:
        raise ValueError(f"{source}: cannot build the policy from its cfg: {err}") from err


def _dp_key(ours: str) -> str:
    for field in ("obs", "action"):
        prefix = f"{field}_normalizer."
        if ours.startswith(prefix):
            return f"normalizer.params_dict.{field}.{ours[len(prefix):]}"
    return ours


def _map_state_dict(state: Mapping, policy: DPLowdimPolicy, source: str, which: str) -> dict[str, torch.Tensor]:
    """DP policy state dict -> ours: ``model.*`` key for key, ``normalizer.params_dict.{obs,action}.{scale,offset}``."""
    mapped: dict[str, torch.Tensor] = {}
    unexpected: list[str] = []
    for key, value in state.items():
        if not isinstance(key, str):
            unexpected.append(repr(key))
            continue
        ours: str | None = None
        if key.startswith("model."):
            ours = key
        elif key.startswith("normalizer.params_dict."):
            parts = key.split(".")[2:]
            if len(parts) == 2 and parts[0] in ("obs", "action") and parts[1] in ("scale", "offset"):
                ours = f"{parts[0]}_normalizer.{parts[1]}"
            elif len(parts) == 3 and parts[0] in ("obs", "action") and parts[1] == "input_stats":
                continue  # min/max/mean/std of the training data: not needed
            else:
                unexpected.append(key)
                continue
        elif key in ("_dummy_variable", "mask_generator._dummy_variable"):
            continue  # DP's ModuleAttrMixin placeholders
        else:
            unexpected.append(key)
            continue
        if not isinstance(value, torch.Tensor):
            raise ValueError(f"{source}: state_dicts[{which!r}][{key!r}] is a {type(value).__name__}, not a tensor")
        mapped[ours] = value
    expected = policy.state_dict()
    missing = [_dp_key(k) for k in expected if k not in mapped]
    extra = unexpected + [k for k in mapped if k not in expected]
    if missing or extra:
        raise ValueError(
            f"{source}: state_dicts[{which!r}] does not match the cfg's DiffusionUnetLowdimPolicy: missing "
            f"{missing[:6]}{'...' if len(missing) > 6 else ''}, unexpected {extra[:6]}{'...' if len(extra) > 6 else ''}"
        )
    for key, want in expected.items():
        got = mapped[key]
        if tuple(got.shape) != tuple(want.shape):
            raise ValueError(f"{source}: tensor {_dp_key(key)!r} in state_dicts[{which!r}] has shape "
                             f"{tuple(got.shape)}, the cfg expects {tuple(want.shape)}")
        if not got.is_floating_point():
            raise ValueError(f"{source}: tensor {_dp_key(key)!r} in state_dicts[{which!r}] has dtype {got.dtype}")
    return mapped


# ---------------------------------------------------------------------------------------------
# DiffusionUnetImagePolicy (MultiImageObsEncoder, ResNet-18)
# ---------------------------------------------------------------------------------------------

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class _DPNormalizer(nn.Module):
    """One field of DP's ``LinearNormalizer``: ``x * scale + offset`` (``scale`` / ``offset`` broadcast)."""

    def __init__(self, shape: tuple[int, ...]):
        super().__init__()
        self.register_buffer("scale", torch.ones(shape))
        self.register_buffer("offset", torch.zeros(shape))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.scale.to(x.dtype) + self.offset.to(x.dtype)

    def unnormalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.offset.to(x.dtype)) / self.scale.to(x.dtype)


class _DPResNet(nn.Module):
    """torchvision's ResNet-18 with ``fc = Identity`` as DP's ``get_resnet`` builds it (GroupNorm): 512 features."""

    def __init__(self):
        super().__init__()
        self.trunk = resnet18_trunk(group_norm=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.flatten(torch.mean(self.trunk(x), dim=(-2, -1)), start_dim=1)  # avgpool, flatten, fc=Identity


class _RobomimicVisualCore(nn.Module):
    """robomimic 0.2.0's ``VisualCore`` as DP's hybrid policy uses it, then the ``ObservationEncoder``'s ReLU.

    ``ResNet18Conv`` (torchvision's trunk, GroupNorm as DP's ``obs_encoder_group_norm``), robomimic's
    ``SpatialSoftmax`` (1x1 conv to ``num_kp`` maps, ``softmax(maps / temperature)`` over positions,
    expected ``(x, y)`` from the ``pos_x`` / ``pos_y`` buffers), flatten, ``Linear``, ReLU.
    """

    def __init__(self, feature_hw: tuple[int, int], num_kp: int, feature_dim: int):
        super().__init__()
        self.trunk = resnet18_trunk(group_norm=True)
        self.height, self.width = feature_hw
        self.num_kp = num_kp
        self.keypoint_conv = nn.Conv2d(512, num_kp, kernel_size=1)
        self.register_buffer("temperature", torch.ones(1))
        self.register_buffer("pos_x", torch.zeros(1, self.height * self.width))
        self.register_buffer("pos_y", torch.zeros(1, self.height * self.width))
        self.out = nn.Linear(2 * num_kp, feature_dim)
        self.feature_dim = feature_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        maps = self.keypoint_conv(self.trunk(x)).reshape(-1, self.height * self.width)
        attention = torch.softmax(maps / self.temperature, dim=-1)
        expected = torch.cat([torch.sum(self.pos_x * attention, dim=1, keepdim=True),
                              torch.sum(self.pos_y * attention, dim=1, keepdim=True)], dim=1)
        keypoints = expected.view(-1, self.num_kp * 2)
        return torch.relu(self.out(keypoints))


_TORCHVISION_STEM = {"conv1": "0", "bn1": "1", "layer1": "4", "layer2": "5", "layer3": "6", "layer4": "7"}


def _module_name(key: str) -> str:
    return key.replace(".", "__")


class DPImagePolicy(DiffusionPolicyAdapter, nn.Module):
    """A Diffusion Policy ``DiffusionUnetImagePolicy`` (``MultiImageObsEncoder``, global cond) as an adapter.

    Observations under DP's ``shape_meta`` keys in env units: images float in ``[0, 1]``
    ``(B, n_obs_steps, C, H, W)``, low-dim ``(B, n_obs_steps, D)``. :meth:`encode` is DP's
    ``predict_action`` up to ``global_cond``: the normaliser (``x * scale + offset`` per key; DP's image
    range normaliser maps ``[0, 1]`` to ``[-1, 1]``), then per image key the eval-time transform
    (centre crop when ``crop_shape`` is set and ``random_crop`` is true, as ``CropRandomizer`` does in
    eval; *no* crop when ``random_crop`` is false, which is what DP's ``MultiImageObsEncoder`` does,
    since it never uses the centre crop it builds; then ImageNet normalisation when
    ``imagenet_norm``), the ResNet-18 (GroupNorm, global average pool, 512 features), features in
    sorted rgb-key order, then the sorted low-dim keys, and the steps flattened.
    """

    def __init__(self, *, horizon: int, action_dim: int, n_obs_steps: int, n_action_steps: int, action_start: int,
                 rgb_shapes: Mapping[str, tuple[int, int, int]], low_dim_shapes: Mapping[str, tuple[int, ...]],
                 crop_shape: tuple[int, int] | None, imagenet_norm: bool, share_rgb_model: bool,
                 unet: Mapping[str, Any], scheduler_config: Mapping[str, Any], dp_scheduler: str,
                 num_inference_steps: int, source: str = "", dp_config: dict | None = None,
                 dp_pickles: dict | None = None, encoder: str = "resnet", key_order: tuple[str, ...] = (),
                 robomimic_core: Mapping[str, Any] | None = None):
        nn.Module.__init__(self)
        self.encoder_kind = encoder  # 'resnet' (MultiImageObsEncoder) or 'robomimic' (hybrid: VisualCore)
        self.horizon, self.action_dim = int(horizon), int(action_dim)
        self.n_obs_steps, self.n_action_steps = int(n_obs_steps), int(n_action_steps)
        self._action_start = int(action_start)
        self.rgb_keys = tuple(sorted(rgb_shapes))
        self.low_dim_keys = tuple(sorted(low_dim_shapes))
        self._shapes = {**{k: tuple(v) for k, v in rgb_shapes.items()},
                        **{k: tuple(v) for k, v in low_dim_shapes.items()}}
        self.crop_shape = tuple(crop_shape) if crop_shape is not None else None
        self.imagenet_norm = bool(imagenet_norm)
        self.share_rgb_model = bool(share_rgb_model)
        names = ["rgb"] if self.share_rgb_model else [_module_name(k) for k in self.rgb_keys]
        # robomimic's ObservationEncoder: all keys in shape_meta order; MultiImageObsEncoder: sorted rgb, sorted low-dim
        self.key_order = tuple(key_order) if encoder == "robomimic" else (*self.rgb_keys, *self.low_dim_keys)
        if encoder == "robomimic":
            core = dict(robomimic_core or {})
            self.rgb_models = nn.ModuleDict({name: _RobomimicVisualCore(**core) for name in names})
            rgb_dim = int(core["feature_dim"])
        else:
            self.rgb_models = nn.ModuleDict({name: _DPResNet() for name in names})
            rgb_dim = 512
        self.register_buffer("imagenet_mean", torch.tensor(IMAGENET_MEAN).reshape(3, 1, 1))
        self.register_buffer("imagenet_std", torch.tensor(IMAGENET_STD).reshape(3, 1, 1))
        self.obs_feature_dim = rgb_dim * len(self.rgb_keys) + sum(int(v[0]) for v in low_dim_shapes.values())
        self.cond_dim = self.obs_feature_dim * self.n_obs_steps
        self.model = ConditionalUnet1D(UNet1DConfig.from_dict({**dict(unet), "input_dim": self.action_dim,
                                                               "global_cond_dim": self.cond_dim}))
        self.obs_normalizers = nn.ModuleDict()
        self.action_normalizer = _DPNormalizer((self.action_dim,))
        self.scheduler_config = dict(scheduler_config)
        self.dp_scheduler = dp_scheduler
        self.num_inference_steps = int(num_inference_steps)
        self.source = source
        self.weights = "ema_model"
        self.dp_config = dp_config or {}
        self.dp_pickles = dp_pickles or {}

    # ---- adapter interface
    @property
    def denoiser(self) -> nn.Module:
        return self.model

    @property
    def head(self) -> nn.Conv1d:
        return self.model.head

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return (*self.rgb_keys, *self.low_dim_keys)

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        return {k: self._shapes[k] for k in self.obs_keys}

    @property
    def action_start(self) -> int:
        return self._action_start

    @property
    def scheduler(self):
        return make_scheduler(self.scheduler_config, self.dp_scheduler)

    def sampler_defaults(self) -> dict[str, Any]:
        """``FPGConfig`` settings that reproduce DP's own sampler: ``num_inference_steps`` and ``scheduler``."""
        return {"num_inference_steps": self.num_inference_steps, "scheduler": self.dp_scheduler}

    def normalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.action_normalizer.normalize(actions)

    def unnormalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.action_normalizer.unnormalize(actions)

    def _transform(self, images: torch.Tensor) -> torch.Tensor:
        if self.crop_shape is not None:
            top, left = center_crop_box(images.shape[-2], images.shape[-1], self.crop_shape)
            images = images[..., top:top + self.crop_shape[0], left:left + self.crop_shape[1]]
        if self.imagenet_norm:
            images = (images - self.imagenet_mean.to(images.dtype)) / self.imagenet_std.to(images.dtype)
        return images

    def encode(self, obs_history: ObsHistory) -> torch.Tensor:
        batch = self.check_obs_history(obs_history)
        flat: dict[str, torch.Tensor] = {}
        for key in self.obs_keys:
            value = obs_history[key]
            if not value.is_floating_point():
                raise ValueError(f"obs_history[{key!r}] has dtype {value.dtype}; DP policies take floating point "
                                 f"observations (images in [0, 1])")
            if tuple(value.shape[2:]) != self._shapes[key]:
                raise ValueError(f"obs_history[{key!r}] must be (B, {self.n_obs_steps}, "
                                 f"{', '.join(map(str, self._shapes[key]))}), got {tuple(value.shape)}")
            normalized = self.obs_normalizers[_module_name(key)].normalize(value.to(self.dtype))
            flat[key] = normalized.reshape(-1, *normalized.shape[2:])  # (B * To, ...), step fastest
        features = []
        if self.encoder_kind == "robomimic":
            for key in self.key_order:
                features.append(self.rgb_models[_module_name(key)](self._transform(flat[key]))
                                if key in self.rgb_keys else flat[key])
            return torch.cat(features, dim=-1).reshape(batch, -1)
        if self.share_rgb_model and self.rgb_keys:
            images = torch.cat([self._transform(flat[k]) for k in self.rgb_keys], dim=0)  # (N * B * To, ...)
            shared = self.rgb_models["rgb"](images).reshape(len(self.rgb_keys), batch * self.n_obs_steps, -1)
            features.append(torch.moveaxis(shared, 0, 1).reshape(batch * self.n_obs_steps, -1))
        else:
            features += [self.rgb_models[_module_name(k)](self._transform(flat[k])) for k in self.rgb_keys]
        features += [flat[k] for k in self.low_dim_keys]
        return torch.cat(features, dim=-1).reshape(batch, -1)

    def predict_eps(self, noisy_actions: torch.Tensor, timesteps: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.model(noisy_actions, timesteps, global_cond=cond)


_IMAGE_POLICY_KEYS = {"_target_", "shape_meta", "noise_scheduler", "obs_encoder", "horizon", "n_action_steps",
                      "n_obs_steps", "num_inference_steps", "obs_as_global_cond", "diffusion_step_embed_dim",
                      "down_dims", "kernel_size", "n_groups", "cond_predict_scale"}
_OBS_ENCODER_KEYS = {"_target_", "shape_meta", "rgb_model", "resize_shape", "crop_shape", "random_crop",
                     "use_group_norm", "share_rgb_model", "imagenet_norm"}


def build_dp_image_policy(cfg: ConfigView, pickles: Mapping | None = None) -> DPImagePolicy:
    """Build (untrained) :class:`DPImagePolicy` from a DP ``DiffusionUnetImagePolicy`` config."""
    source = cfg.source
    policy_cfg = _mapping(cfg, "policy")
    unknown = set(policy_cfg) - _IMAGE_POLICY_KEYS
    if unknown:
        raise ValueError(f"{source}: unsupported DiffusionUnetImagePolicy settings {sorted(unknown)} (supported: "
                         f"{sorted(_IMAGE_POLICY_KEYS)}; DP passes extra ones to scheduler.step)")
    if not cfg.get("policy.obs_as_global_cond", True):
        raise ValueError(f"{source}: obs_as_global_cond=False (observations by inpainting) is not supported; "
                         f"only obs_as_global_cond=True")
    if cfg.get("policy.obs_encoder._target_", None) != DP_OBS_ENCODER:
        raise ValueError(f"{source}: obs_encoder {cfg.get('policy.obs_encoder._target_', None)!r} is not "
                         f"supported; only {DP_OBS_ENCODER}")
    unknown = set(_mapping(cfg, "policy.obs_encoder")) - _OBS_ENCODER_KEYS
    if unknown:
        raise ValueError(f"{source}: unsupported MultiImageObsEncoder settings {sorted(unknown)}")
    rgb_target = cfg.get("policy.obs_encoder.rgb_model._target_", None)
    rgb_name = cfg.get("policy.obs_encoder.rgb_model.name", None)
    rgb_weights = cfg.get("policy.obs_encoder.rgb_model.weights", None)
    if rgb_target != DP_GET_RESNET or rgb_name != "resnet18" or str(rgb_weights).lower() == "r3m":
        raise ValueError(f"{source}: rgb_model {rgb_target!r} name={rgb_name!r} weights={rgb_weights!r} is not "
                         f"supported; only {DP_GET_RESNET} with name='resnet18' (weights null or ImageNet; "
                         f"not r3m)")
    if cfg.get("policy.obs_encoder.use_group_norm", False) is not True:
        raise ValueError(f"{source}: obs_encoder.use_group_norm="
                         f"{cfg.get('policy.obs_encoder.use_group_norm', False)!r} (BatchNorm) is not supported; "
                         f"only use_group_norm=True")
    if cfg.get("policy.obs_encoder.resize_shape", None) is not None:
        raise ValueError(f"{source}: obs_encoder.resize_shape={cfg.get('policy.obs_encoder.resize_shape')!r} is "
                         f"not supported; only resize_shape=null")
    crop = cfg.get("policy.obs_encoder.crop_shape", None)
    if crop is not None and (not isinstance(crop, list) or len(crop) != 2
                             or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in crop)):
        raise ValueError(f"{source}: obs_encoder.crop_shape={crop!r} is not supported; only null or one [h, w] "
                         f"for all cameras")
    random_crop = cfg.get("policy.obs_encoder.random_crop", True)
    # DP's MultiImageObsEncoder: random_crop=True -> CropRandomizer (eval: centre crop); False -> no crop at all
    crop_shape = tuple(crop) if crop is not None and random_crop else None
    for key in ("share_rgb_model", "imagenet_norm", "random_crop"):
        if not isinstance(cfg.get(f"policy.obs_encoder.{key}", False), bool):
            raise ValueError(f"{source}: obs_encoder.{key} should be true or false")
    common = _image_common(cfg, crop_shape)
    try:
        return DPImagePolicy(**common, crop_shape=crop_shape,
                             imagenet_norm=bool(cfg.get("policy.obs_encoder.imagenet_norm", False)),
                             share_rgb_model=bool(cfg.get("policy.obs_encoder.share_rgb_model", False)),
                             dp_pickles=dict(pickles or {}))
    except (ValueError, TypeError) as err:
        raise ValueError(f"{source}: cannot build the policy from its cfg: {err}") from err


_HYBRID_POLICY_KEYS = {"_target_", "shape_meta", "noise_scheduler", "horizon", "n_action_steps", "n_obs_steps",
                       "num_inference_steps", "obs_as_global_cond", "crop_shape", "diffusion_step_embed_dim",
                       "down_dims", "kernel_size", "n_groups", "cond_predict_scale", "obs_encoder_group_norm",
                       "eval_fixed_crop"}
#: what DP's hybrid policy gets from robomimic's bc_rnn / image / square / ph config (VisualCore settings)
ROBOMIMIC_NUM_KP = 32
ROBOMIMIC_FEATURE_DIM = 64


def build_dp_hybrid_policy(cfg: ConfigView, pickles: Mapping | None = None) -> DPImagePolicy:
    """Build (untrained) :class:`DPImagePolicy` from a DP ``DiffusionUnetHybridImagePolicy`` config."""
    source = cfg.source
    unknown = set(_mapping(cfg, "policy")) - _HYBRID_POLICY_KEYS
    if unknown:
        raise ValueError(f"{source}: unsupported DiffusionUnetHybridImagePolicy settings {sorted(unknown)} "
                         f"(supported: {sorted(_HYBRID_POLICY_KEYS)}; DP passes extra ones to scheduler.step)")
    if not cfg.get("policy.obs_as_global_cond", True):
        raise ValueError(f"{source}: obs_as_global_cond=False (observations by inpainting) is not supported; "
                         f"only obs_as_global_cond=True")
    for key in ("obs_encoder_group_norm", "eval_fixed_crop"):
        if cfg.get(f"policy.{key}", False) is not True:
            raise ValueError(f"{source}: {key}={cfg.get(f'policy.{key}', False)!r} is not supported; only "
                             f"{key}=True (what every DP hybrid config uses: GroupNorm, DP's centre crop in eval)")
    crop = cfg.get("policy.crop_shape", [76, 76])
    if crop is not None and (not isinstance(crop, list) or len(crop) != 2
                             or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in crop)):
        raise ValueError(f"{source}: crop_shape={crop!r} is not supported; only null or [h, w]")
    crop_shape = tuple(crop) if crop is not None else None
    common = _image_common(cfg, crop_shape)
    rgb = common["rgb_shapes"]
    if rgb:
        height, width = crop_shape or next(iter(rgb.values()))[1:]
        if len({v for v in rgb.values()}) != 1:
            raise ValueError(f"{source}: rgb inputs of different shapes {rgb} are not supported")
        _, fh, fw = resnet18_feature_shape(height, width)
    else:
        fh = fw = 1
    order = tuple(cfg.get("policy.shape_meta.obs"))
    try:
        return DPImagePolicy(**common, crop_shape=crop_shape, imagenet_norm=False, share_rgb_model=False,
                             dp_pickles=dict(pickles or {}), encoder="robomimic", key_order=order,
                             robomimic_core={"feature_hw": (fh, fw), "num_kp": ROBOMIMIC_NUM_KP,
                                             "feature_dim": ROBOMIMIC_FEATURE_DIM})
    except (ValueError, TypeError) as err:
        raise ValueError(f"{source}: cannot build the policy from its cfg: {err}") from err


def _image_common(cfg: ConfigView, crop_shape: tuple[int, int] | None) -> dict[str, Any]:
    """shape_meta, U-Net, scheduler and action indexing of DP's image policies (constructor arguments)."""
    source = cfg.source
    meta = _mapping(cfg, "policy.shape_meta")
    obs_meta = meta.get("obs")
    if not isinstance(obs_meta, Mapping) or not obs_meta:
        raise ValueError(f"{source}: policy.shape_meta.obs must be a non-empty mapping")
    rgb_shapes: dict[str, tuple[int, int, int]] = {}
    low_dim_shapes: dict[str, tuple[int, ...]] = {}
    for key in obs_meta:
        shape = cfg.get(f"policy.shape_meta.obs.{key}.shape")
        kind = cfg.get(f"policy.shape_meta.obs.{key}.type", "low_dim")
        if not isinstance(shape, list) or not all(isinstance(d, int) and d > 0 for d in shape):
            raise ValueError(f"{source}: shape_meta.obs.{key}.shape={shape!r} should be a list of positive ints")
        if kind == "rgb":
            if len(shape) != 3 or shape[0] != 3:
                raise ValueError(f"{source}: rgb input {key!r} has shape {shape}; expected [3, H, W]")
            if crop_shape is not None and (crop_shape[0] > shape[1] or crop_shape[1] > shape[2]):
                raise ValueError(f"{source}: crop_shape {list(crop_shape)} does not fit {key!r} {shape}")
            rgb_shapes[key] = (shape[0], shape[1], shape[2])
        elif kind == "low_dim":
            if len(shape) != 1:
                raise ValueError(f"{source}: low_dim input {key!r} has shape {shape}; only 1-D is supported")
            low_dim_shapes[key] = (shape[0],)
        else:
            raise ValueError(f"{source}: shape_meta type {kind!r} of {key!r} is not supported (rgb, low_dim)")
    action_shape = cfg.get("policy.shape_meta.action.shape", None)
    if not isinstance(action_shape, list) or len(action_shape) != 1:
        raise ValueError(f"{source}: shape_meta.action.shape={action_shape!r} should be [action_dim]")
    horizon = _require(cfg, "policy.horizon", int)
    n_obs_steps = _require(cfg, "policy.n_obs_steps", int)
    n_action_steps = _require(cfg, "policy.n_action_steps", int)
    down_dims = cfg.get("policy.down_dims", [256, 512, 1024])
    if not isinstance(down_dims, list) or not down_dims or not all(isinstance(d, int) for d in down_dims):
        raise ValueError(f"{source}: policy.down_dims={down_dims!r} should be a list of ints")
    factor = 2 ** (len(down_dims) - 1)
    if horizon % factor:
        raise ValueError(f"{source}: horizon {horizon} is not divisible by {factor} (len(down_dims) = "
                         f"{len(down_dims)}); DP's U-Net cannot run it either")
    unet = {"diffusion_step_embed_dim": cfg.get("policy.diffusion_step_embed_dim", 256), "down_dims": down_dims,
            "kernel_size": cfg.get("policy.kernel_size", 5), "n_groups": cfg.get("policy.n_groups", 8),
            "cond_predict_scale": bool(cfg.get("policy.cond_predict_scale", True))}  # DP's image-policy defaults
    scheduler, kind = _scheduler_settings(cfg)
    steps = cfg.get("policy.num_inference_steps", None)
    if steps is None:
        steps = scheduler.get("num_train_timesteps", 1000)
    latency = cfg.get("n_latency_steps", 0)
    if not isinstance(latency, int) or not 0 <= latency < n_action_steps:
        raise ValueError(f"{source}: n_latency_steps={latency!r} should be an int in [0, n_action_steps)")
    start = n_obs_steps - 1 + latency  # predict_action: start = To - 1; DP's env runner drops the latency steps
    if start + n_action_steps - latency > horizon:
        raise ValueError(f"{source}: actions {start}..{start + n_action_steps - latency} do not fit the horizon "
                         f"{horizon}")
    return {"horizon": horizon, "action_dim": action_shape[0], "n_obs_steps": n_obs_steps,
            "n_action_steps": n_action_steps - latency, "action_start": start, "rgb_shapes": rgb_shapes,
            "low_dim_shapes": low_dim_shapes, "unet": unet, "scheduler_config": scheduler, "dp_scheduler": kind,
            "num_inference_steps": int(steps), "source": source, "dp_config": dict(cfg.root)}


def _image_ours(key: str, policy: DPImagePolicy) -> str | None:
    """Our key for one of DP's image-policy state-dict keys (None: ignored)."""
    if key.endswith("_dummy_variable") or ".input_stats." in key:
        return None
    if key.startswith("model."):
        return key
    if key.startswith("normalizer.params_dict."):
        field, _, stat = key[len("normalizer.params_dict."):].rpartition(".")
        if field == "action" and stat in ("scale", "offset"):
            return f"action_normalizer.{stat}"
        if field in policy.obs_keys and stat in ("scale", "offset"):
            return f"obs_normalizers.{_module_name(field)}.{stat}"
        return ""
    if policy.encoder_kind == "robomimic" and key.startswith("obs_encoder.obs_nets."):
        name, _, rest = key[len("obs_encoder.obs_nets."):].partition(".")
        ours = f"rgb_models.{_module_name(name)}."
        if rest.startswith("backbone.nets."):
            return ours + "trunk." + rest[len("backbone.nets."):]
        if rest.startswith(("nets.0.", "nets.1.")):
            return None  # VisualCore.nets = Sequential(backbone, pool, ...): the same tensors again
        if rest in ("pool.nets.weight", "pool.nets.bias"):
            return ours + "keypoint_conv." + rest.rsplit(".", 1)[1]
        if rest in ("pool.temperature", "pool.pos_x", "pool.pos_y"):
            return ours + rest[len("pool."):]
        if rest in ("nets.3.weight", "nets.3.bias"):
            return ours + "out." + rest.rsplit(".", 1)[1]
        return ""
    prefix = "obs_encoder.key_model_map."
    if key.startswith(prefix):
        name, _, rest = key[len(prefix):].partition(".")
        head, _, tail = rest.partition(".")
        if head in _TORCHVISION_STEM:
            return f"rgb_models.{_module_name(name)}.trunk.{_TORCHVISION_STEM[head]}.{tail}"
    return ""


def _map_image_state_dict(state: Mapping, policy: DPImagePolicy, source: str, which: str) -> dict[str, torch.Tensor]:
    mapped: dict[str, torch.Tensor] = {}
    unexpected: list[str] = []
    for key, value in state.items():
        ours = _image_ours(key, policy) if isinstance(key, str) else ""
        if ours is None:
            continue
        if not ours:
            unexpected.append(repr(key) if not isinstance(key, str) else key)
            continue
        if not isinstance(value, torch.Tensor) or not value.is_floating_point():
            raise ValueError(f"{source}: state_dicts[{which!r}][{key!r}] is not a floating-point tensor")
        mapped[ours] = value
    own = policy.state_dict()
    expected = [k for k in own if not k.startswith("imagenet_")]
    for key in policy.obs_keys:  # DP's normaliser holds one field per obs key
        for stat in ("scale", "offset"):
            name = f"obs_normalizers.{_module_name(key)}.{stat}"
            if name in mapped and name not in own:
                expected.append(name)
    missing = [k for k in expected if k not in mapped]
    extra = unexpected + [k for k in mapped if k not in expected]
    if missing or extra:
        raise ValueError(f"{source}: state_dicts[{which!r}] does not match the cfg's DiffusionUnetImagePolicy: "
                         f"missing {missing[:6]}{'...' if len(missing) > 6 else ''}, unexpected {extra[:6]}"
                         f"{'...' if len(extra) > 6 else ''}")
    for key in expected:
        if key in own and tuple(mapped[key].shape) != tuple(own[key].shape):
            raise ValueError(f"{source}: tensor for {key!r} in state_dicts[{which!r}] has shape "
                             f"{tuple(mapped[key].shape)}, the cfg expects {tuple(own[key].shape)}")
    return mapped


def _load_image_policy(policy: DPImagePolicy, state: Mapping, source: str, which: str) -> None:
    mapped = _map_image_state_dict(state, policy, source, which)
    normalizers = {}
    for key in policy.obs_keys:
        scale = mapped.pop(f"obs_normalizers.{_module_name(key)}.scale", None)
        offset = mapped.pop(f"obs_normalizers.{_module_name(key)}.offset", None)
        if scale is None or offset is None:
            raise ValueError(f"{source}: state_dicts[{which!r}] has no normaliser for obs key {key!r}")
        shape = policy.obs_shapes[key]
        for name, tensor in (("scale", scale), ("offset", offset)):
            try:
                torch.broadcast_shapes(tuple(tensor.shape), shape)
            except RuntimeError as err:
                raise ValueError(f"{source}: normalizer {key}.{name} has shape {tuple(tensor.shape)}, which does "
                                 f"not broadcast to {shape}") from err
        if not torch.isfinite(scale).all() or (scale == 0).any():
            raise ValueError(f"{source}: normalizer scale of {key!r} has zero or non-finite entries")
        norm = _DPNormalizer(tuple(scale.shape))
        norm.scale.copy_(scale.to(torch.float32))
        norm.offset.copy_(offset.to(torch.float32))
        normalizers[_module_name(key)] = norm
    policy.obs_normalizers = nn.ModuleDict(normalizers)
    with torch.no_grad():
        result = policy.load_state_dict({k: v.to(torch.float32) for k, v in mapped.items()}, strict=False)
    leftover = [k for k in result.missing_keys if not k.startswith(("imagenet_", "obs_normalizers."))]
    if leftover or result.unexpected_keys:
        raise RuntimeError(f"internal key mapping error: {leftover} {result.unexpected_keys}")
    scale = policy.action_normalizer.scale
    if not torch.isfinite(scale).all() or (scale == 0).any():
        raise ValueError(f"{source}: normalizer scale of 'action' has zero or non-finite entries")


def load_dp_checkpoint(path: str | Path, use_ema: bool | None = None) -> DPLowdimPolicy | DPImagePolicy:
    """Load a Diffusion Policy workspace checkpoint (``latest.ckpt``) as a :class:`DPLowdimPolicy`.

    ``use_ema``: None (default) takes ``state_dicts['ema_model']`` when present, else ``'model'``;
    True / False insist on one of them. Nothing in the file is executed (see the module docstring).
    Raises ``ValueError`` naming the file for anything unreadable, unsafe or unsupported.
    """
    source = str(path)
    payload = read_dp_checkpoint(path)
    cfg = ConfigView(payload["cfg"], source)
    builders = {DP_IMAGE_POLICY: build_dp_image_policy, DP_HYBRID_POLICY: build_dp_hybrid_policy}
    policy = builders.get(cfg.get("policy._target_", None), build_dp_lowdim_policy)(cfg, payload["pickles"])
    state_dicts = payload["state_dicts"]
    has_ema = isinstance(state_dicts.get("ema_model"), Mapping)
    if use_ema is None:
        which = "ema_model" if has_ema else "model"
    else:
        which = "ema_model" if use_ema else "model"
    state = state_dicts.get(which)
    if not isinstance(state, Mapping):
        raise ValueError(f"{source}: state_dicts has no {which!r} (found {sorted(map(str, state_dicts))})")
    if isinstance(policy, DPImagePolicy):
        _load_image_policy(policy, state, source, which)
        policy.weights = which
        policy.eval()
        logger.info("loaded %s (%s weights): DiffusionUnetImagePolicy, cameras %s, low-dim %s, horizon %d, "
                    "n_obs_steps %d, %s x %d", source, which, policy.rgb_keys, policy.low_dim_keys, policy.horizon,
                    policy.n_obs_steps, policy.dp_scheduler, policy.num_inference_steps)
        return policy
    mapped = _map_state_dict(state, policy, source, which)
    with torch.no_grad():
        policy.load_state_dict({k: v.to(torch.float32) for k, v in mapped.items()})
    for field in ("obs", "action"):
        scale = getattr(policy, f"{field}_normalizer").scale
        if not torch.isfinite(scale).all() or (scale == 0).any():
            raise ValueError(f"{source}: normalizer scale of {field!r} has zero or non-finite entries")
    policy.weights = which
    policy.eval()
    logger.info("loaded %s (%s weights): horizon %d, n_obs_steps %d, n_action_steps %d, action_start %d, %s x %d",
                source, which, policy.horizon, policy.n_obs_steps, policy.n_action_steps, policy.action_start,
                policy.dp_scheduler, policy.num_inference_steps)
    return policy


def is_dp_checkpoint_path(path: str | Path) -> bool:
    """Whether ``load_policy`` should treat ``path`` as a Diffusion Policy checkpoint (a ``.ckpt`` file)."""
    return Path(path).suffix == ".ckpt"


__all__ = [
    "ALLOWED_GLOBALS",
    "ConfigView",
    "DPImagePolicy",
    "DPLowdimPolicy",
    "RestrictedUnpickler",
    "UnsafeCheckpointError",
    "build_dp_hybrid_policy",
    "build_dp_image_policy",
    "build_dp_lowdim_policy",
    "check_zip_entries",
    "is_dp_checkpoint_path",
    "load_dp_checkpoint",
    "read_dp_checkpoint",
    "restricted_loads",
    "restricted_pickle_module",
    "safe_eval",
]
