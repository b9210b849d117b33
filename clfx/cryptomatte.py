"""Cryptomatte (specification 1.2.0): ID mattes selected by name, from the layers a renderer writes.

A layer is described in the header by ``cryptomatte/<key>/name`` (the channel prefix), ``hash``
(``MurmurHash3_32``), ``conversion`` (``uint32_to_float32``) and ``manifest`` (JSON: name -> the id's 8 hex
digits) or ``manif_file`` (a JSON sidecar beside the image). Its rank channels ``<name>00``, ``<name>01``...
each hold two (id, coverage) pairs in R,G and B,A (spelled ``R,G,B,A`` or ``red,green,blue,alpha``); an id is
the float32 whose bits are the name's hash (with bit 23 flipped where the exponent would be 0 or 255, so no id
is a denormal, an infinity or a NaN). The matte of a set of names is the summed coverage of their ids over
the ranks; the kernel (``cryptomatte.cl``) compares ids as float bits.

Names select with ``*`` (any run) and ``?`` (one character); ``\\*``, ``\\?``, ``\\,`` and ``\\\\`` are the literal
characters. A text that is exactly a manifest name selects that name alone (names may hold ``*``, ``?``,
``[``, ``]`` and commas); otherwise it is split at unescaped commas, and each item is a name or a pattern.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clfx.errors import InputError, did_you_mean

#: what the specification allows (and all clfx reads)
HASH = "MurmurHash3_32"
CONVERSION = "uint32_to_float32"
_SPELLINGS = (("R", "G", "B", "A"), ("red", "green", "blue", "alpha"))


class CryptomatteError(InputError):
    """A Cryptomatte layer that cannot be used as written (one line naming the file and the layer)."""


@dataclass
class CryptoLayer:
    """One Cryptomatte layer of a file, as its header describes it (``problem``: why it cannot be decoded)."""

    path: str
    key: str
    name: str
    hash: str | None = None
    conversion: str | None = None
    manifest: dict[str, int] | None = None  # name -> id bits (uint32)
    manifest_source: str | None = None  # "header", the sidecar's path, or None
    ranks: list[tuple[str, str, str, str]] = field(default_factory=list)  # channel names of each rank
    problem: str | None = None

    @property
    def where(self) -> str:
        return f"{self.path}: Cryptomatte layer {self.name!r}"

    def check(self, need_manifest: bool = True) -> None:
        """CryptomatteError when the layer cannot be decoded (or has no manifest and one is needed)."""
        if self.problem:
            raise CryptomatteError(f"{self.where}: {self.problem}")
        if need_manifest and self.manifest is None:
            raise CryptomatteError(f"{self.where}: no manifest (neither a 'manifest' attribute nor a 'manif_file' "
                                   f"sidecar), so names cannot be resolved")

    def name_of(self, id_bits: int) -> str | None:
        """The manifest name of an id (None when the manifest has none)."""
        for name, bits in (self.manifest or {}).items():
            if bits == id_bits:
                return name
        return None


def layers_from_header(attrs: dict[str, Any], channels: list[str], path: str) -> list[CryptoLayer]:
    """Every Cryptomatte layer of a header, in the order of their names; a layer with a problem (bad hash or
    conversion, unreadable manifest, missing ranks) is listed with it, not raised, so ``clfx info`` can show
    all of them."""
    by_key: dict[str, dict[str, Any]] = {}
    for k, v in attrs.items():
        parts = str(k).split("/")
        if len(parts) == 3 and parts[0].lower() == "cryptomatte":
            by_key.setdefault(parts[1], {})[parts[2].lower()] = v
    layers = []
    for key, meta in by_key.items():
        name = str(meta.get("name") or "")
        if not name:
            continue
        layer = CryptoLayer(path, key, name, meta.get("hash"), meta.get("conversion"))
        layer.problem = _problem(layer, meta, channels)
        layers.append(layer)
    return sorted(layers, key=lambda lay: lay.name)


def _problem(layer: CryptoLayer, meta: dict[str, Any], channels: list[str]) -> str | None:
    if layer.hash != HASH:
        return f"hash {layer.hash!r} is not {HASH} (the only hash of the specification)"
    if layer.conversion != CONVERSION:
        return f"conversion {layer.conversion!r} is not {CONVERSION}"
    layer.ranks = rank_channels(layer.name, channels)
    if not layer.ranks:
        return f"no rank channels ({layer.name}00.R/G/B/A...)"
    try:
        if "manifest" in meta:
            layer.manifest, layer.manifest_source = parse_manifest(str(meta["manifest"])), "header"
        elif "manif_file" in meta:
            side = Path(layer.path).parent / str(meta["manif_file"])
            try:
                text = side.read_bytes().decode("utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                return f"manifest sidecar {side}: {getattr(exc, 'strerror', None) or exc}"
            layer.manifest, layer.manifest_source = parse_manifest(text), str(side)
    except ValueError as exc:
        return f"manifest: {exc}"
    return None


def rank_channels(name: str, channels: list[str]) -> list[tuple[str, str, str, str]]:
    """The rank channels of layer ``name``: ``name00`` .. ``nameNN``, consecutive, each with four channels."""
    have = {c.lower(): c for c in channels}
    out = []
    for k in range(100):
        rank = None
        for spelling in _SPELLINGS:
            names = [f"{name}{k:02d}.{c}" for c in spelling]
            if all(n.lower() in have for n in names):
                rank = tuple(have[n.lower()] for n in names)
                break
        if rank is None:
            break
        out.append(rank)
    return out


def parse_manifest(text: str) -> dict[str, int]:
    """A manifest's JSON (name -> 8 hex digits) as name -> id bits; ValueError saying what is wrong."""
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError("not a JSON object of names")
    out = {}
    for name, hexid in doc.items():
        if not isinstance(hexid, str) or not re.fullmatch(r"[0-9a-fA-F]{1,8}", hexid):
            raise ValueError(f"{name!r}: {hexid!r} is not an id in hex")
        out[str(name)] = int(hexid, 16)
    return out


def find_layer(layers: list[CryptoLayer], wanted: str | None, where: str) -> CryptoLayer:
    """The layer named ``wanted`` (default: the first), or a CryptomatteError listing the layers."""
    if not layers:
        raise CryptomatteError(f"{where}: no Cryptomatte layer in the inputs (clfx info lists a file's layers)")
    if wanted is None:
        return layers[0]
    for layer in layers:
        if layer.name == wanted:
            return layer
    names = [lay.name for lay in layers]
    raise CryptomatteError(f"{where}: no Cryptomatte layer {wanted!r}{did_you_mean(wanted, names)}; layers: "
                           f"{', '.join(names)}")


def _pattern_regex(pattern: str) -> re.Pattern:
    out, k = [], 0
    while k < len(pattern):
        c = pattern[k]
        if c == "\\" and k + 1 < len(pattern):
            out.append(re.escape(pattern[k + 1]))
            k += 2
            continue
        out.append(".*" if c == "*" else "." if c == "?" else re.escape(c))
        k += 1
    return re.compile("".join(out), re.S)


def _split_unescaped(text: str) -> list[str]:
    items, cur, k = [], "", 0
    while k < len(text):
        if text[k] == "\\" and k + 1 < len(text):
            cur += text[k:k + 2]
            k += 2
        elif text[k] == ",":
            items.append(cur)
            cur, k = "", k + 1
        else:
            cur, k = cur + text[k], k + 1
    return [i.strip() for i in items + [cur] if i.strip()]


def select(layer: CryptoLayer, texts: tuple[str, ...] | list[str]) -> dict[str, int]:
    """The names (and ids) ``texts`` select in ``layer``'s manifest; a text that matches nothing is a
    CryptomatteError with a did-you-mean."""
    layer.check()
    manifest = layer.manifest or {}
    chosen: dict[str, int] = {}
    for text in texts:
        if text in manifest:
            chosen[text] = manifest[text]
            continue
        for item in _split_unescaped(text):
            literal = re.sub(r"\\(.)", r"\1", item)
            if literal in manifest:
                chosen[literal] = manifest[literal]
                continue
            rx = _pattern_regex(item)
            hits = [n for n in manifest if rx.fullmatch(n)]
            if not hits:
                raise CryptomatteError(f"{layer.where}: {item!r} matches no name of the manifest"
                                       f"{did_you_mean(literal, list(manifest))} ({len(manifest)} names; clfx info "
                                       f"lists them)")
            chosen.update({n: manifest[n] for n in hits})
    return chosen


def check_ranks(layer: CryptoLayer, ranks: np.ndarray) -> None:
    """Ids and coverages must be finite (ids never are NaN or infinite by the specification)."""
    for k, chans in enumerate(layer.ranks):
        bad = ~np.isfinite(ranks[k])
        if bad.any():
            c = int(np.argwhere(bad.reshape(-1, 4).any(axis=0))[0][0])
            what = "ids" if c in (0, 2) else "coverages"
            raise CryptomatteError(f"{layer.where}: rank channel {chans[c]} holds non-finite {what} (NaN or Inf), "
                                   f"which no Cryptomatte writer stores")


def id_floats(ids) -> np.ndarray:
    """Id bits as the float32 values the rank channels hold."""
    return np.asarray(list(ids), dtype=np.uint32).view(np.float32)


def pick(layer: CryptoLayer, ranks: np.ndarray, x: int, y: int) -> tuple[str | None, int | None, float]:
    """The object under pixel (x, y): the id of highest coverage there, its manifest name, and the coverage."""
    best, cov = None, 0.0
    for k in range(ranks.shape[0]):
        v = ranks[k, y, x]
        for i in (0, 2):
            if v[i + 1] > cov:
                best, cov = int(np.float32(v[i]).view(np.uint32)), float(v[i + 1])
    return (layer.name_of(best) if best is not None else None), best, cov
