"""Tiny randomly initialised detectors, saved like real ones, to run the model code path offline.

No detector weights can be downloaded here, so tests (and anyone without weights) build a
model from its transformers config with tiny sizes, plus a real tokenizer over a tiny
vocabulary, and save both with ``save_pretrained``. The result loads through exactly the path
real weights take (``AutoModelForZeroShotObjectDetection`` / ``AutoProcessor``). Its scores
are random: it checks plumbing, not perception.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

ARCHES = ("owlvit", "owlv2", "grounding-dino")


def _letters(words: Iterable[str]) -> list[str]:
    return sorted({c for w in words for c in w.lower() if not c.isspace()})


def _clip_tokenizer(out: Path, words: Iterable[str]):
    """A CLIP BPE tokenizer with one token per character (no merges): every word is spellable."""
    from transformers import CLIPTokenizer

    vocab = {"!": 0}  # CLIP's pad; OWL masks queries whose first id is 0, so start must not be 0
    for c in _letters(words):
        vocab.setdefault(c, len(vocab))
        vocab.setdefault(c + "</w>", len(vocab))
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    (out / "vocab.json").write_text(json.dumps(vocab))
    (out / "merges.txt").write_text("#version: 0.2\n")
    return CLIPTokenizer(str(out / "vocab.json"), str(out / "merges.txt"), pad_token="!")


def _bert_tokenizer(out: Path, words: Iterable[str]):
    from transformers import BertTokenizer

    pieces = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", ".", *_letters(words)]
    pieces += [f"##{c}" for c in _letters(words)]
    (out / "vocab.txt").write_text("\n".join(dict.fromkeys(pieces)) + "\n")
    return BertTokenizer(str(out / "vocab.txt"))


def build_tiny_model(arch: str, out: str | Path, words: Iterable[str] = "abcdefghijklmnopqrstuvwxyz", seed: int = 0):
    """Write a tiny random ``arch`` detector with its processor to ``out``; returns the path."""
    import torch
    import transformers as tf

    if arch not in ARCHES:
        raise ValueError(f"arch must be one of {', '.join(ARCHES)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    words = list(words)
    torch.manual_seed(seed)
    if arch in ("owlvit", "owlv2"):
        tokenizer = _clip_tokenizer(out, words)
        text = dict(
            vocab_size=len(tokenizer),
            hidden_size=32,
            intermediate_size=64,
            num_hidden_layers=2,
            num_attention_heads=2,
            max_position_embeddings=16,
            bos_token_id=len(tokenizer) - 2,
            eos_token_id=len(tokenizer) - 1,
            pad_token_id=0,
        )
        vision = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2, image_size=64)
        vision["patch_size"] = 16
        if arch == "owlvit":
            config = tf.OwlViTConfig(text_config=text, vision_config=vision, projection_dim=32)
            model = tf.OwlViTForObjectDetection(config)
            size = {"height": 64, "width": 64}
            image_processor = tf.OwlViTImageProcessor(size=size, crop_size=size)
            processor = tf.OwlViTProcessor(image_processor=image_processor, tokenizer=tokenizer)
        else:
            config = tf.Owlv2Config(text_config=text, vision_config=vision, projection_dim=32)
            model = tf.Owlv2ForObjectDetection(config)
            image_processor = tf.Owlv2ImageProcessor(size={"height": 64, "width": 64})
            processor = tf.Owlv2Processor(image_processor=image_processor, tokenizer=tokenizer)
    else:
        tokenizer = _bert_tokenizer(out, words)
        config = tf.GroundingDinoConfig(
            backbone_config=dict(
                model_type="swin",
                image_size=64,
                embed_dim=16,
                depths=[1, 1, 1, 1],
                num_heads=[1, 1, 1, 1],
                window_size=4,
                out_features=["stage2", "stage3", "stage4"],
                out_indices=[2, 3, 4],
            ),
            text_config=dict(
                model_type="bert",
                vocab_size=len(tokenizer),
                hidden_size=32,
                num_hidden_layers=1,
                num_attention_heads=2,
                intermediate_size=64,
                max_position_embeddings=64,
            ),
            d_model=32,
            encoder_layers=1,
            decoder_layers=2,  # the shared box head needs at least two decoder layers to tie
            encoder_ffn_dim=64,
            decoder_ffn_dim=64,
            encoder_attention_heads=2,
            decoder_attention_heads=2,
            num_queries=20,
            max_text_len=32,
            encoder_n_points=1,
            decoder_n_points=1,
        )
        model = tf.GroundingDinoForObjectDetection(config)
        image_processor = tf.GroundingDinoImageProcessor(size={"shortest_edge": 64, "longest_edge": 96})
        processor = tf.GroundingDinoProcessor(image_processor=image_processor, tokenizer=tokenizer)
    model.eval().save_pretrained(out)
    processor.save_pretrained(out)
    return out
