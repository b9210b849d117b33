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

from clfx.errors import InputError, did_you_mean, shown
from clfx.files import read_input_text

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
            side, problem = _sidecar(Path(layer.path), str(meta["manif_file"]))
            if problem:
                return problem
            try:
                text = read_input_text(side, "manifest sidecar", MAX_MANIFEST_BYTES)
            except InputError as exc:
                return str(exc)
            layer.manifest, layer.manifest_source = parse_manifest(text), str(side)
    except ValueError as exc:
        return f"manifest: {exc}"
    return None


#: the largest manifest sidecar read, and the longest name a manifest may hold
MAX_MANIFEST_BYTES = 64 << 20
MAX_NAME_CHARS = 4096
#: the longest --matte pattern
MAX_PATTERN_CHARS = 1024


def _sidecar(image: Path, name: str) -> tuple[Path, str | None]:
    """The manifest sidecar a header's ``manif_file`` names, and why it is refused: the specification puts it
    beside the image, so the name must be relative and resolve (links followed) inside the image's own folder;
    a hostile file cannot make clfx read ``/dev/zero`` or ``../../secret.json``."""
    folder = image.parent.resolve()
    if not name or "\0" in name or Path(name).is_absolute():
        return image, f"manifest sidecar {shown(name)!s}: not a file name relative to the image's folder; refused"
    side = (image.parent / name)
    try:
        real = side.resolve()
    except (OSError, RuntimeError):
        return side, f"manifest sidecar {shown(side)}: cannot be resolved; refused"
    if not real.is_relative_to(folder):
        return side, (f"manifest sidecar {shown(name)}: outside the image's folder {shown(folder)}; refused "
                      f"(a manifest file lies beside its image)")
    return side, None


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
    for k, (name, hexid) in enumerate(doc.items()):
        if len(name) > MAX_NAME_CHARS:
            raise ValueError(f"entry {k + 1}: a name of {len(name)} characters (at most {MAX_NAME_CHARS})")
        if not isinstance(hexid, str) or not re.fullmatch(r"[0-9a-fA-F]{1,8}", hexid):
            raise ValueError(f"entry {k + 1} of {len(doc)}: its id is not 1-8 hex digits")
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


class Wildcard:
    """A ``*``/``?`` pattern (``\\`` escapes the next character) matched in time linear in the name times the
    pattern, never by backtracking: the pattern is cut at its stars into fixed-length pieces; the first must
    start the name, the last must end it, and each one between is found at its leftmost place after the one
    before (greedy leftmost is exact for globs). ``*a*a*a*b`` on 4096 ``a`` takes milliseconds."""

    def __init__(self, pattern: str) -> None:
        if len(pattern) > MAX_PATTERN_CHARS:
            raise CryptomatteError(f"a --matte pattern of {len(pattern)} characters; at most {MAX_PATTERN_CHARS}")
        pieces, cur, k = [], [], 0
        while k < len(pattern):
            c = pattern[k]
            if c == "\\" and k + 1 < len(pattern):
                cur.append(re.escape(pattern[k + 1]))
                k += 2
                continue
            if c == "*":
                pieces.append(cur)
                cur = []
            else:
                cur.append("." if c == "?" else re.escape(c))
            k += 1
        pieces.append(cur)
        self.star = len(pieces) > 1
        self.sizes = [len(p) for p in pieces]
        self.rx = [re.compile("".join(p), re.S) for p in pieces]

    def fullmatch(self, name: str) -> bool:
        if not self.star:
            return len(name) == self.sizes[0] and self.rx[0].fullmatch(name) is not None
        first, last = self.sizes[0], self.sizes[-1]
        if len(name) < first + last or not self.rx[0].match(name):
            return False
        pos, end = first, len(name) - last
        for rx, size in zip(self.rx[1:-1], self.sizes[1:-1]):
            m = rx.search(name, pos, end)
            if m is None:
                return False
            pos = m.start() + size
        return self.rx[-1].fullmatch(name, end) is not None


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
            rx = Wildcard(item)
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
