"""facefuse: facial expression sequences from one neutral face photo.

The same engine as the ``facefuse`` command (shape by an Active Shape Model, texture by
Expression Ratio Images, the training sample nearest in shape providing the ratio), with
numpy arrays in and out::

    import facefuse
    fx = facefuse.Synthesizer()                    # the built-in model and samples
    happy = fx.synthesize("me.jpg", "happy", phi=0.7)
    for phi, frame in fx.sequence(photo, {"happy": 0.6, "surprise": 0.3}, frames=11):
        ...

Images are ``uint8`` arrays of shape (H, W) (grey), (H, W, 3) (RGB) or (H, W, 4) (RGBA), or
paths to PNG or JPEG files; a result has the shape of the array given (a path's: RGB, or RGBA
where the photo has transparency). Landmarks are (68, 2) ``float64`` arrays of the iBUG 68
points in numpy's 0-based pixel coordinates (the ``.pts`` files facefuse writes count from 1).
"""

from __future__ import annotations

import json
import os
from typing import Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _facefuse

__all__ = [
    "EXPRESSIONS",
    "METHODS",
    "Error",
    "InputError",
    "NotFoundError",
    "Plan",
    "Synthesizer",
    "read_image",
]

#: Every expression name facefuse knows (a dataset may lack contempt).
EXPRESSIONS: List[str] = list(_facefuse.EXPRESSIONS)
#: The synthesis methods: fusion (the paper's), eri, linear, warp, aam.
METHODS: List[str] = list(_facefuse.METHODS)


class Error(Exception):
    """Something facefuse refuses: the message is the one the command line gives."""


class InputError(Error, ValueError):
    """A bad argument: an array's dtype or shape, an unknown name, a number out of range."""


class NotFoundError(Error, FileNotFoundError):
    """A path that does not exist."""


_facefuse._set_error_classes(Error, InputError, NotFoundError)

Image = Union[np.ndarray, str, "os.PathLike[str]"]
ExpressionSpec = Union[str, Mapping[str, float]]


def read_image(path: Union[str, "os.PathLike[str]"]) -> np.ndarray:
    """A PNG or JPEG file as an (H, W, 3) ``uint8`` array, (H, W, 4) where a pixel is not
    opaque, read with facefuse's own reader (and its size limits)."""
    return _facefuse.read_image(os.fspath(path))


def _image(image: Image):
    if isinstance(image, np.ndarray):
        return image
    if isinstance(image, (str, os.PathLike)):
        return os.fspath(image)
    return image  # the native side names what it got


def _parts(expression: ExpressionSpec) -> List[Tuple[str, float]]:
    if isinstance(expression, str):
        return [(expression, 1.0)]
    if isinstance(expression, Mapping):
        parts = []
        for name, weight in expression.items():
            try:
                value = float(weight)
            except (TypeError, ValueError):
                raise InputError(f"the intensity of {name} is {weight!r}, not a number") from None
            parts.append((str(name), value))
        return parts
    raise InputError(
        f"expression must be a name such as 'happy' or a mix such as "
        f"{{'happy': 0.6, 'surprise': 0.3}}, not {type(expression).__name__}"
    )


def _landmarks(landmarks) -> Optional[np.ndarray]:
    if landmarks is None:
        return None
    try:
        array = np.asarray(landmarks, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"landmarks must be a (68, 2) array of numbers: {e}") from None
    if array.ndim != 2:
        raise InputError(
            f"landmarks must be a (68, 2) array (x, y per point, 0-based pixels), "
            f"got shape {array.shape}"
        )
    return np.ascontiguousarray(array)


class Plan:
    """A photo's synthesis in one expression (or a mix), built once: each frame is a render.

    ``render(phi)`` gives the frame at intensity ``phi`` in [0, 1]; ``phi = 0`` is the photo
    itself for every method but ``aam``. One plan renders on one thread at a time; plans of
    one :class:`Synthesizer` may render on several threads at once (the GIL is released).
    """

    def __init__(self, native, expressions: List[str]):
        self._native = native
        #: The expressions of the plan, in order.
        self.expressions = expressions

    def render(self, phi: float = 1.0) -> np.ndarray:
        """The frame at intensity ``phi`` in [0, 1] (a mix: each expression at ``phi`` times its
        intensity)."""
        return self._native.render(float(phi))

    def render_weights(self, weights: Sequence[float]) -> np.ndarray:
        """The frame at one intensity per expression of the plan, scaled back as a whole where
        together they would fold the face's mesh."""
        return self._native.render_weights([float(w) for w in weights])

    @property
    def info(self) -> List[Dict[str, object]]:
        """What each expression's plan was built from: method, expression, the sample chosen
        and its distance, and any warnings."""
        return self._native.info

    @property
    def landmarks(self) -> np.ndarray:
        """The photo's 68 landmarks the plan was built on (given or found), 0-based pixels."""
        return self._native.landmarks

    @property
    def kept(self) -> float:
        """The share of a mix kept so that it does not fold the face's mesh (1: all of it)."""
        return self._native.kept

    @property
    def gpu(self) -> bool:
        """Whether the frames come from the GPU (else from the CPU reference renderer)."""
        return self._native.gpu

    def __repr__(self) -> str:
        return f"<facefuse.Plan {'+'.join(self.expressions)}, {'gpu' if self.gpu else 'cpu'}>"


class Synthesizer:
    """A facefuse session: a shape model, the samples its ratio images come from, a renderer.

    ``Synthesizer()`` uses the built-in synthetic faces' model and samples;
    ``Synthesizer(model="model.json", dataset="ckplus/")`` a model file (``facefuse train``)
    and a dataset folder (``facefuse import`` or ``facefuse synth``), as the command line
    takes them. ``backend`` is ``"auto"`` (the GPU if there is one, else the CPU reference),
    ``"gpu"`` or ``"cpu"``. Building one trains the shape model (milliseconds) and opens the
    device; keep it for the whole run.
    """

    def __init__(
        self,
        model: Optional[Union[str, "os.PathLike[str]"]] = None,
        dataset: Optional[Union[str, "os.PathLike[str]"]] = None,
        backend: str = "auto",
    ):
        self._native = _facefuse._Synthesizer(
            None if model is None else os.fspath(model),
            None if dataset is None else os.fspath(dataset),
            backend,
        )

    @property
    def expressions(self) -> List[str]:
        """The expressions this session's model was trained on."""
        return self._native.expressions

    @property
    def gpu(self) -> bool:
        """Whether frames come from the GPU."""
        return self._native.gpu

    def landmarks(self, image: Image, face: Optional[int] = None) -> np.ndarray:
        """The 68 landmarks of the largest face of ``image`` (or face ``face``, counted from 1,
        largest first) as a (68, 2) ``float64`` array in 0-based pixels, found by a face mesh
        learnt on real photos and fitted by the shape model."""
        return self._native.landmarks(_image(image), None if face is None else int(face))

    def plan(
        self,
        image: Image,
        expression: ExpressionSpec,
        landmarks=None,
        method: str = "fusion",
        mouth: str = "auto",
    ) -> Plan:
        """Builds the synthesis of ``image`` in ``expression`` (a name, or a mix such as
        ``{"happy": 0.6, "surprise": 0.3}``) once, to render at any intensity with
        :meth:`Plan.render`. ``landmarks``: the photo's (68, 2) points, found when ``None``.
        ``method``: fusion, eri, linear, warp or aam. ``mouth``: auto, own or sample."""
        parts = _parts(expression)
        native = self._native.plan(
            _image(image), parts, _landmarks(landmarks), method, mouth
        )
        return Plan(native, [name for name, _ in parts])

    def synthesize(
        self,
        image: Image,
        expression: ExpressionSpec,
        phi: float = 1.0,
        landmarks=None,
        method: str = "fusion",
        mouth: str = "auto",
    ) -> np.ndarray:
        """``image`` in ``expression`` at intensity ``phi`` in [0, 1], as an array of the
        image's shape and dtype; ``phi = 0`` returns the photo exactly. See :meth:`plan` for
        the arguments; a plan renders many intensities faster."""
        return self.plan(image, expression, landmarks, method, mouth).render(phi)

    def sequence(
        self,
        image: Image,
        expression: ExpressionSpec,
        frames: int = 11,
        landmarks=None,
        method: str = "fusion",
        mouth: str = "auto",
    ) -> Iterator[Tuple[float, np.ndarray]]:
        """``(phi, frame)`` for ``frames`` intensities evenly from 0 to 1, rendered one at a
        time as they are asked for (a long sequence is never held)."""
        frames = int(frames)
        if frames < 1:
            raise InputError(f"frames must be at least 1, got {frames}")
        plan = self.plan(image, expression, landmarks, method, mouth)
        for i in range(frames):
            phi = 1.0 if frames == 1 else i / (frames - 1)
            yield phi, plan.render(phi)

    def timeline(
        self,
        image: Image,
        keyframes,
        landmarks=None,
        method: str = "fusion",
        mouth: str = "auto",
    ) -> Iterator[Tuple[float, np.ndarray]]:
        """``(t, frame)`` for every frame of a keyframed sequence, at its frame rate: a path to
        a timeline file (as ``facefuse export --timeline`` takes), or its contents, a dict
        ``{"fps": 30, "keyframes": [{"t": 0, "mix": {}}, {"t": 1.5, "mix": {"happy": 0.8},
        "ease": "ease-in-out"}]}`` or the list of keyframes alone."""
        if isinstance(keyframes, (str, os.PathLike)):
            path = os.fspath(keyframes)
            if not os.path.exists(path):
                raise NotFoundError(f"timeline {path}: no such file or folder")
            with open(path, encoding="utf-8") as f:
                text = f.read()
        else:
            spec = {"keyframes": list(keyframes)} if isinstance(keyframes, (list, tuple)) else keyframes
            try:
                text = json.dumps(spec)
            except (TypeError, ValueError) as e:
                raise InputError(f"timeline: {e}") from None
        fps, expressions, weights = _facefuse._timeline_frames(text)
        if not expressions:
            raise InputError("timeline: no keyframe names an expression")
        plan = self.plan(image, {e: 1.0 for e in expressions}, landmarks, method, mouth)
        for i, w in enumerate(weights):
            yield i / fps, plan.render_weights(w)

    def __repr__(self) -> str:
        return f"<facefuse.Synthesizer {', '.join(self.expressions)}; {'gpu' if self.gpu else 'cpu'}>"
