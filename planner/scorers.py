"""Scorers: CLIP models that embed texts and images; similarity is the cosine of the two.

Every scorer is an open_clip model built by open_clip's own ``create_model_and_transforms``.
Scorers are looked up by spec string in a registry of prefixes::

    openclip:ViT-B-32/openai          an open_clip architecture with a pretrained tag (the paper's setting)
    openclip:ViT-B-32/path/to/ckpt.pt an architecture with a local checkpoint file
    openclip:ViT-B-32/random          random weights (speed benchmarks only)
    openclip:local-dir:/path/folder   a self-contained open_clip folder (config + weights)
    embedded[:NAME]                   the project's own contour-trained model (planner/embedded/)

The backends are one explicit list, :data:`BACKENDS` (no registration by import side effect).
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import socket
import urllib.parse
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner import embedded
from planner.errors import ScorerError, UnknownScorer, WeightsUnavailable, first_line

ScorerFactory = Callable[[str], "Scorer"]
#: weight_files(rest_of_spec) -> the files whose content defines the scorer's weights.
WeightFiles = Callable[[str], list[Path]]


@dataclass(frozen=True)
class Backend:
    """One kind of scorer: specs ``prefix`` or ``prefix:REST`` are built by ``factory(REST)``.

    ``weight_files(REST)`` names the local files holding the weights, so that results cached for a
    spec are not reused once its weights change (see :func:`scorer_fingerprint`).
    """

    prefix: str
    factory: ScorerFactory
    help: str
    weight_files: WeightFiles


def _backend(spec: str) -> tuple[Backend, str]:
    """The backend of ``spec`` and the rest of the spec; UnknownScorer when none has its prefix."""
    prefix, _, rest = spec.partition(":")
    by_prefix = {b.prefix: b for b in BACKENDS}
    if not spec or prefix not in by_prefix:
        raise UnknownScorer(f"unknown scorer {spec!r}; known prefixes: {', '.join(sorted(by_prefix))}")
    return by_prefix[prefix], rest


def scorer_backend(spec: str) -> tuple[str, str]:
    """(the prefix of the backend that reads ``spec``, the rest of the spec); UnknownScorer when none does."""
    backend, rest = _backend(spec)
    return backend.prefix, rest


def scorer_fingerprint(spec: str) -> str:
    """A string that changes whenever the scorer named by ``spec`` would score differently:
    the spec plus a digest of its local weight files (without building the model)."""
    try:
        backend, rest = _backend(spec)
    except UnknownScorer:
        return spec
    files = backend.weight_files(rest)
    digests = [file_digest(str(f), f.stat().st_size, f.stat().st_mtime_ns) for f in files if f.is_file()]
    return spec if not digests else f"{spec}#{'+'.join(digests)}"


@functools.cache
def file_digest(path: str, size: int, mtime_ns: int) -> str:
    """First 16 hex digits of the SHA-256 of a file (cached per size and modification time)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def list_scorers() -> dict[str, str]:
    """Scorer prefixes and their one-line help."""
    return {b.prefix: b.help for b in BACKENDS}


def create_scorer(spec: str, device: str | None = None) -> Scorer:
    """Build the scorer named by ``spec`` (see the module docstring); ``device`` defaults to CUDA if present."""
    backend, rest = _backend(spec)
    scorer = backend.factory(rest)
    if device is not None:
        scorer.to(device)
    return scorer


@dataclass
class Scorer:
    """An open_clip model with its tokenizer and image normalisation.

    ``encode_images`` takes rendered images as uint8 arrays (B, H, W, 3) at ``image_size`` and
    normalises them in one batched tensor operation (no per-image PIL transforms).
    """

    id: str
    model: Any
    tokenizer: Any
    image_size: int
    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    batch_size: int = 256
    device: str = "cpu"
    #: encoder threads on a CPU (0: one per torch thread; see :meth:`encoder_threads`)
    workers: int = 0
    _text_cache: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def to(self, device: str) -> Scorer:
        """Move the model to ``device`` (``cpu`` or ``cuda``)."""
        self.model.to(device)
        self.device = device
        return self

    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        """Unit-norm text embeddings, (T, D) float32; each distinct text is encoded once."""
        import torch

        missing = [t for t in dict.fromkeys(texts) if t not in self._text_cache]
        if missing:
            with torch.inference_mode():
                tokens = self.tokenizer(missing).to(self.device)
                emb = self.model.encode_text(tokens).float()
                emb = torch.nn.functional.normalize(emb, dim=-1).cpu().numpy()
            self._text_cache.update(zip(missing, emb, strict=True))
        return np.stack([self._text_cache[t] for t in texts])

    def encode_images(self, images: np.ndarray) -> np.ndarray:
        """Unit-norm image embeddings, (B, D) float32, of uint8 images (B, image_size, image_size, 3)."""
        if images.ndim != 4 or images.shape[1:] != (self.image_size, self.image_size, 3):
            raise ScorerError(
                f"images must be (B, {self.image_size}, {self.image_size}, 3), got {tuple(images.shape)}"
            )
        mean, std = self._mean_std()

        def pixels(start: int, stop: int):
            chunk = _torch().from_numpy(np.ascontiguousarray(images[start:stop]))
            x = chunk.to(self.device).permute(0, 3, 1, 2).float().div_(255.0)
            return (x - mean) / std

        return self._submit(pixels, len(images))()

    def encode_masks(self, masks: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
        """:meth:`encode_images` of two-colour images given as masks (B, image_size, image_size) bool:
        ``rgb`` where True, white elsewhere. The same embeddings, bit for bit (the model sees the same
        normalised pixels, in the same memory layout), without building or normalising the RGB images."""
        return self.submit_masks(masks, rgb)()

    def submit_masks(self, masks: np.ndarray, rgb: tuple[int, int, int]) -> Callable[[], np.ndarray]:
        """:meth:`encode_masks`, started: the model works on the encoder threads (see :attr:`workers`)
        while the caller goes on; calling the returned function waits for the embeddings (B, D)."""
        torch = _torch()
        size = self.image_size
        if masks.ndim != 3 or masks.shape[1:] != (size, size):
            raise ScorerError(f"masks must be (B, {size}, {size}), got {tuple(masks.shape)}")
        mean, std = self._mean_std()
        # the two colours through encode_images' own steps: uint8 -> /255 -> (x - mean) / std
        two = torch.tensor([list(rgb), [255, 255, 255]], dtype=torch.uint8, device=self.device)
        two = ((two.view(2, 1, 1, 3).permute(0, 3, 1, 2).float().div_(255.0) - mean) / std).permute(0, 2, 3, 1)
        fg, bg = two[0, 0, 0], two[1, 0, 0]
        masks = np.ascontiguousarray(masks)

        def pixels(start: int, stop: int):
            m = torch.from_numpy(masks[start:stop]).to(self.device)
            return torch.where(m[..., None], fg, bg).permute(0, 3, 1, 2)  # (B, 3, H, W), channels-last as there

        return self._submit(pixels, len(masks))

    def _mean_std(self):
        torch = _torch()
        mean = torch.tensor(self.mean, device=self.device).view(1, 3, 1, 1)
        std = torch.tensor(self.std, device=self.device).view(1, 3, 1, 1)
        return mean, std

    def _embed(self, pixels: Callable[[int, int], Any], start: int, stop: int) -> np.ndarray:
        """Unit-norm embeddings of images ``start:stop``, one forward pass."""
        torch = _torch()
        with torch.inference_mode():
            emb = self.model.encode_image(pixels(start, stop)).float()
            return torch.nn.functional.normalize(emb, dim=-1).cpu().numpy()

    def _submit(self, pixels: Callable[[int, int], Any], n: int) -> Callable[[], np.ndarray]:
        """Embeddings of ``n`` images whose normalised pixels ``pixels(start, stop)`` gives: in batches
        of at most :attr:`batch_size`, each split into equal parts for the encoder threads on a CPU
        (the embedded model's embeddings depend neither on the batch they are in, for batches of 4 or
        more, nor on the number of threads: tests/planner/test_planner_scorers.py). Returns the
        function that waits for them."""
        if n == 0:
            empty = np.zeros((0, self.embed_dim), dtype=np.float32)
            return lambda: empty
        threads = self.encoder_threads()
        spans = []
        for start in range(0, n, self.batch_size):
            spans += _parts(start, min(n, start + self.batch_size), threads)
        if threads == 1 or n < MIN_THREADED:
            done = np.concatenate([self._embed(pixels, a, b) for a, b in spans])
            return lambda: done
        pool = encoder_pool(threads)
        futures = [pool.submit(self._embed, pixels, a, b) for a, b in spans]
        return lambda: np.concatenate([f.result() for f in futures])

    def encoder_threads(self) -> int:
        """How many encoder threads work on a batch: :attr:`workers`, or on a CPU by default one per
        thread torch would use (each then runs the model with one thread of its own: on the 2-core
        machine two single-threaded passes side by side beat one two-threaded pass, and the search's
        own work goes on beside them); 1 on a GPU."""
        if self.device != "cpu":
            return 1
        return self.workers if self.workers > 0 else _torch().get_num_threads()

    @property
    def embed_dim(self) -> int:
        """Dimension of the joint embedding space."""
        return int(self.encode_texts([""]).shape[1])

    def similarity(self, text: str, images: np.ndarray) -> np.ndarray:
        """Cosine similarity (B,) float64 of one text with each image."""
        t = self.encode_texts([text])[0]
        return (self.encode_images(images) @ t).astype(np.float64)


#: The smallest part of a batch the encoder threads get (fewer images cost more each; below 4 images
#: the model's kernels, and so its embeddings, differ: see planner.shape.MIN_SHARED_BATCH).
MIN_PART = 64


#: Fewer images than this are encoded on the caller's thread, with torch's own threads: a single-threaded
#: pass of the embedded model over 4-15 images gives other last bits than over more (a two-threaded
#: one does not), so the encoder threads only see batches of this many or more.
MIN_THREADED = 16


def _parts(start: int, stop: int, threads: int) -> list[tuple[int, int]]:
    """``start:stop`` cut into ``threads`` (or fewer, none below :data:`MIN_PART`) near-equal spans."""
    k = max(1, min(threads, (stop - start) // MIN_PART))
    cuts = [start + (stop - start) * i // k for i in range(k + 1)]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def encoder_pool(threads: int):
    """The process's encoder threads (a ``ThreadPoolExecutor``), each running torch with one thread of
    its own: torch's thread count is per thread once a thread has used it, so it is set to 1 while
    the threads start and put back after (the caller's own count is unchanged). A forked child (the
    training's dataset workers) gets threads of its own."""
    return _encoder_pool(threads, os.getpid())


@functools.cache
def _encoder_pool(threads: int, pid: int):
    import threading
    from concurrent.futures import ThreadPoolExecutor

    torch = _torch()
    saved = torch.get_num_threads()
    ready = threading.Barrier(threads)

    def start() -> int:
        torch.ones(2).sum()  # the thread's torch thread count is fixed at its first operation
        ready.wait()
        return torch.get_num_threads()

    torch.set_num_threads(1)
    try:
        pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="clipswarm-encoder")
        counts = [f.result() for f in [pool.submit(start) for _ in range(threads)]]
    finally:
        torch.set_num_threads(saved)
    if counts != [1] * threads:
        raise ScorerError(f"encoder threads run torch with {counts} threads, not 1 each")
    return pool


def _torch():
    import torch

    return torch


def fold_batch_norms(tower: Any) -> Any:
    """The image tower (in eval mode) with every BatchNorm folded into the convolution it follows.

    A scorer only ever runs the model for inference, where a BatchNorm is a fixed per-channel scale
    and shift: folding it into the convolution's weights saves a pass over each activation (the
    embedded ResNet encodes 1.1-1.2 times as many images a second on the encoder threads, 1.2-1.5
    on one; docs/scorer.md, "Session 12"). The embeddings move by float rounding only (cosine
    within 3e-7, and the same formations at the paper's budget). torch.fx finds the pairs
    from the traced graph, so a convolution is folded only where its output feeds that BatchNorm
    alone. A tower without BatchNorms (a ViT) is returned as it is; one torch.fx cannot trace too.
    """
    torch = _torch()
    if tower.training or not any(isinstance(m, torch.nn.BatchNorm2d) for m in tower.modules()):
        return tower
    from torch.fx.experimental.optimization import fuse

    try:
        return fuse(tower)
    except Exception:  # noqa: BLE001 - torch.fx raises many kinds on code it cannot trace; keep the tower as it is
        return tower


def scorer_from_open_clip(spec_id: str, model_name: str, pretrained: str | None) -> Scorer:
    """Build a :class:`Scorer` through ``open_clip.create_model_and_transforms`` (the one loading path)."""
    from planner.torchcompat import import_open_clip

    open_clip = import_open_clip()
    local = pretrained is not None and Path(pretrained).exists()
    if pretrained is not None and not local:
        _check_weights_reachable(open_clip, model_name, pretrained)
    where = f" from {pretrained}" if local else ""
    try:
        model, _, preprocess = open_clip.create_model_and_transforms(model_name, pretrained=pretrained)
    except pickle.UnpicklingError as exc:  # torch.load's weights-only reader: not a checkpoint of tensors
        raise ScorerError(f"cannot build open_clip model {model_name!r}{where}: not a checkpoint that torch "
                          "can load as weights only (a corrupt or foreign file)") from exc
    except (RuntimeError, ValueError, OSError, KeyError, TypeError, EOFError) as exc:
        # a failed download of a hub tag; else a corrupt checkpoint, a local model config missing its fields
        if pretrained is not None and not local and type(exc) is not FileNotFoundError and _network_failure(exc):
            raise WeightsUnavailable(_weights_hint(model_name, pretrained)) from exc
        raise ScorerError(f"cannot build open_clip model {model_name!r}{where}: {first_line(exc)}") from exc
    model.eval()
    mean, std = _normalisation(preprocess)
    size = model.visual.image_size
    size = int(size[0] if isinstance(size, (tuple, list)) else size)
    model.visual = fold_batch_norms(model.visual)
    scorer = Scorer(
        id=spec_id,
        model=model,
        tokenizer=open_clip.get_tokenizer(model_name),
        image_size=size,
        mean=mean,
        std=std,
    )
    import torch

    return scorer.to("cuda" if torch.cuda.is_available() else "cpu")


def _network_failure(exc: BaseException) -> bool:
    """True when open_clip's RuntimeError wraps a failed download: an OSError (no route, offline hub,
    not in the local cache) in its chain of causes. Told by type, not by the message's words."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, OSError):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def _normalisation(preprocess: Any) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Mean and std of the Normalize step in an open_clip preprocess pipeline."""
    for step in getattr(preprocess, "transforms", []):
        if type(step).__name__ == "Normalize":
            return tuple(float(v) for v in step.mean), tuple(float(v) for v in step.std)  # type: ignore[return-value]
    raise ScorerError("the model's preprocess has no Normalize step")


def _weights_hint(model_name: str, pretrained: str) -> str:
    return (
        f"weights {model_name}/{pretrained} are not cached and cannot be downloaded here; run once on a machine "
        f"with internet (open_clip caches them), or pass a local checkpoint: openclip:{model_name}/PATH"
    )


def _check_weights_reachable(open_clip: Any, model_name: str, tag: str) -> None:
    """Fail at once (instead of ~50 s of hub retries) when weights are neither cached nor reachable."""
    cfg = open_clip.get_pretrained_cfg(model_name, tag)
    if not cfg:
        tags = ", ".join(open_clip.list_pretrained_tags_by_model(model_name)) or "none"
        raise ScorerError(f"no pretrained tag {tag!r} for {model_name!r} (known tags: {tags}; or give a checkpoint path)")
    if cfg.get("hf_hub"):
        from huggingface_hub import constants, try_to_load_from_cache

        repo_id = cfg["hf_hub"].rstrip("/")
        for filename in ("open_clip_model.safetensors", "open_clip_pytorch_model.bin"):
            if isinstance(try_to_load_from_cache(repo_id, filename), str):
                return
        host = urllib.parse.urlparse(constants.ENDPOINT).hostname or ""
    else:
        host = urllib.parse.urlparse(cfg.get("url", "")).hostname or ""
        cache = Path(os.path.expanduser("~/.cache/clip")) / os.path.basename(cfg.get("url", ""))
        if cache.is_file():
            return
    if os.environ.get("HF_HUB_OFFLINE", "0").lower() in ("1", "true", "yes") or not _reachable(host):
        raise WeightsUnavailable(_weights_hint(model_name, tag))


def _reachable(host: str, timeout_s: float = 3.0) -> bool:
    """True when a TCP connection to ``host``:443 opens within ``timeout_s``."""
    if not host:
        return False
    try:
        with socket.create_connection((host, 443), timeout=timeout_s):
            return True
    except OSError:
        return False


def _openclip_factory(rest: str) -> Scorer:
    """``openclip:ARCH/PRETRAINED`` or ``openclip:local-dir:/folder``."""
    spec_id = f"openclip:{rest}"
    if rest.startswith("local-dir:"):
        folder = rest.removeprefix("local-dir:")
        if not (Path(folder) / "open_clip_config.json").is_file():
            raise ScorerError(f"{folder!r} is not an open_clip model folder (no open_clip_config.json)")
        return scorer_from_open_clip(spec_id, rest, None)
    arch, sep, pretrained = rest.partition("/")
    if not arch or not sep or not pretrained:
        raise UnknownScorer(f"scorer spec {spec_id!r} must be openclip:ARCH/PRETRAINED (e.g. openclip:ViT-B-32/openai)")
    from planner.torchcompat import import_open_clip

    embedded.register_configs()  # the project's own architectures, so their weights can be named by path too
    if arch not in import_open_clip().list_models():
        raise UnknownScorer(f"open_clip has no architecture {arch!r}")
    return scorer_from_open_clip(spec_id, arch, None if pretrained == "random" else pretrained)


def _openclip_weight_files(rest: str) -> list[Path]:
    """Local weight files of an ``openclip:`` spec (none for a pretrained tag: its name pins it)."""
    if rest.startswith("local-dir:"):
        return sorted(Path(rest.removeprefix("local-dir:")).glob("open_clip_*"))
    return [Path(rest.partition("/")[2])]


def _embedded_factory(rest: str) -> Scorer:
    """``embedded`` or ``embedded:<name>``: the shipped config + safetensors, through open_clip."""
    name = rest or embedded.DEFAULT_MODEL
    if not (embedded.CONFIG_DIR / f"{name}.json").is_file():
        known = ", ".join(sorted(p.stem for p in embedded.CONFIG_DIR.glob("*.json"))) or "none"
        raise UnknownScorer(f"no embedded model {name!r} (known: {known})")
    weights = embedded.weights_path(name)
    if not weights.is_file():
        raise ScorerError(
            f"embedded model {name!r} has no weights at {weights}; rebuild them with "
            f"`python -m planner.training.build --name {name}`"
        )
    embedded.register_configs()
    return scorer_from_open_clip(f"embedded:{name}", name, str(weights))


#: every scorer backend, in the order ``list_scorers`` shows them
BACKENDS: tuple[Backend, ...] = (
    Backend("openclip", _openclip_factory,
            "any open_clip model: openclip:ARCH/TAG|PATH|random or openclip:local-dir:DIR", _openclip_weight_files),
    Backend("embedded", _embedded_factory,
            f"the project's contour-trained CLIP model (default {embedded.DEFAULT_MODEL})",
            lambda rest: [embedded.weights_path(rest or embedded.DEFAULT_MODEL)]),
)
