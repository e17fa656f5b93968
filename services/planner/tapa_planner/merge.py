"""Merge a GGUF LoRA adapter into its GGUF base model, once, into a cached file.

llama.cpp applies a runtime adapter as two extra small matrix products at every adapted layer,
on every token; merged weights cost nothing extra. Each adapted tensor is dequantized, gets
``scale * alpha / rank * B @ A`` added (llama.cpp's own formula for a runtime adapter), and is
quantized back to its own type; every other tensor and every metadata field is copied as it is.
Adapted tensors are stored as Q8_0 whatever their type was: re-quantizing them to 4 bits loses
the tuning (TaPA-Bench 64.7 % -> 0 % with Q4_1; Q8_0 scores as the runtime adapter does, see the
planner README). The file is named by a hash of both inputs and the scale, so a changed adapter
gives a new file.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from pathlib import Path

import gguf
import numpy as np

from tapa_shared.errors import ErrorCode, TapaError

log = logging.getLogger("tapa.planner")

# Bump when the merge itself changes: cached files of an older merge are then not reused.
MERGE_VERSION = 1
MERGED_TYPE = gguf.GGMLQuantizationType.Q8_0
_VIRTUAL_FIELDS = ("GGUF.",)  # the reader's own view of the header, not key-value metadata


def _digest(*paths: Path, extra: str) -> str:
    h = hashlib.sha256(f"{MERGE_VERSION}:{extra}".encode())
    for path in paths:
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]


def merged_path(base: Path, adapter: Path, scale: float, cache_dir: Path) -> Path:
    """Where the merge of ``adapter`` into ``base`` lives (whether or not it was made yet)."""
    return cache_dir / f"{base.stem}+{adapter.stem}-merged-{_digest(base, adapter, extra=repr(scale))}.gguf"


def _text(reader: gguf.GGUFReader, key: str) -> str:
    return bytes(reader.fields[key].parts[-1]).decode() if key in reader.fields else ""


def _adapter_deltas(adapter: gguf.GGUFReader, scale: float) -> dict[str, np.ndarray]:
    alpha = float(adapter.fields["adapter.lora.alpha"].parts[-1][0]) if "adapter.lora.alpha" in adapter.fields else 0
    tensors = {t.name: t for t in adapter.tensors}
    deltas = {}
    for name, lora_a in tensors.items():
        if not name.endswith(".lora_a"):
            continue
        target = name.removesuffix(".lora_a")
        a = np.asarray(lora_a.data, np.float32)  # (rank, in)
        b = np.asarray(tensors[f"{target}.lora_b"].data, np.float32)  # (out, rank)
        rank = a.shape[0]
        factor = scale * alpha / rank if alpha else scale
        deltas[target] = factor * (b @ a)
    return deltas


def _copy_fields(reader: gguf.GGUFReader, writer: gguf.GGUFWriter) -> None:
    for field in reader.fields.values():
        if field.name.startswith(_VIRTUAL_FIELDS) or field.name == "general.architecture":
            continue
        kind = field.types[0]
        sub = field.types[-1] if kind == gguf.GGUFValueType.ARRAY else None
        writer.add_key_value(field.name, field.contents(), kind, sub_type=sub)


def merge(base: Path, adapter: Path, out: Path, scale: float = 1.0) -> Path:
    """Write ``base`` with ``adapter`` merged into ``out`` (atomically); bad_model if they do not fit."""
    reader = gguf.GGUFReader(base)
    lora = gguf.GGUFReader(adapter)

    def unfit(why: str) -> TapaError:
        return TapaError(ErrorCode.BAD_MODEL, f"LoRA adapter {adapter} does not fit model {base}: {why}")

    if _text(lora, "general.type") != "adapter" or _text(lora, "adapter.type") != "lora":
        raise unfit("it is not a GGUF LoRA adapter (general.type / adapter.type)")
    if _text(lora, "general.architecture") != _text(reader, "general.architecture"):
        raise unfit(f"it is for {_text(lora, 'general.architecture')!r}, the model is "
                    f"{_text(reader, 'general.architecture')!r}")  # fmt: skip
    deltas = _adapter_deltas(lora, scale)
    by_name = {t.name: t for t in reader.tensors}
    missing = sorted(set(deltas) - set(by_name))
    if missing:
        raise unfit(f"the model has no tensor {missing[0]}")
    arch = _text(reader, "general.architecture")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=out.name, suffix=".tmp")
    os.close(fd)
    try:
        writer = gguf.GGUFWriter(tmp, arch=arch, endianess=reader.endianess)
        _copy_fields(reader, writer)
        writer.add_string("tapa.merged_adapter", adapter.name)
        writer.add_float32("tapa.merged_scale", scale)
        for tensor in reader.tensors:
            kind = tensor.tensor_type
            data = tensor.data
            if tensor.name in deltas:
                try:
                    weights = gguf.quants.dequantize(data, kind).astype(np.float32)
                except NotImplementedError:
                    raise TapaError(
                        ErrorCode.BAD_MODEL,
                        f"cannot merge into {kind.name} tensors ({tensor.name} of {base}): "
                        "set [planner] merge_lora = false to apply the adapter at run time",
                    ) from None
                delta = deltas[tensor.name]
                if weights.shape != delta.shape:
                    raise unfit(f"{tensor.name} is {weights.shape}, the adapter's product is {delta.shape}")
                kind = MERGED_TYPE
                data = gguf.quants.quantize(weights + delta, kind)
            writer.add_tensor(tensor.name, data, raw_dtype=kind)  # quantized data: the writer reads its byte shape
        writer.write_header_to_file()
        writer.write_kv_data_to_file()
        writer.write_tensors_to_file()
        writer.close()
        os.replace(tmp, out)  # atomic: two planners starting together never read half a file
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def merged_model(base: Path, adapter: Path, scale: float, cache_dir: Path) -> Path:
    """The cached merge of ``adapter`` into ``base``, made now if it is not there yet."""
    out = merged_path(base, adapter, scale, cache_dir)
    if not out.is_file():
        log.info("planner: merging %s into %s once (cached as %s)", adapter.name, base.name, out)
        try:
            merge(base, adapter, out, scale)
        except (OSError, ValueError, KeyError, IndexError) as exc:  # gguf-py's ways of meeting a broken file
            raise TapaError(ErrorCode.BAD_MODEL, f"could not merge {adapter} into {base}: {exc}") from None
    return out
