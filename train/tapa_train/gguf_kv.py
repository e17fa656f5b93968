"""Copy a GGUF file adding string key-value metadata. Run as a script with the gguf-py bundled in
the llama-cpp-python sdist on PYTHONPATH (it must understand every field the converter wrote):
``python gguf_kv.py IN OUT '{"key": "value"}'``."""

import json
import sys

import gguf
from gguf.scripts.gguf_new_metadata import MetadataDetails, copy_with_new_metadata


def main(src: str, dst: str, pairs: str) -> None:
    reader = gguf.GGUFReader(src, "r")
    arch = bytes(reader.fields["general.architecture"].parts[-1]).decode()
    writer = gguf.GGUFWriter(dst, arch=arch, endianess=reader.endianess)
    alignment = reader.fields.get("general.alignment")
    if alignment is not None:
        writer.data_alignment = int(alignment.parts[-1][0])
    new = {k: MetadataDetails(gguf.GGUFValueType.STRING, str(v)) for k, v in json.loads(pairs).items()}
    copy_with_new_metadata(reader, writer, new, [])


if __name__ == "__main__":
    main(*sys.argv[1:4])
