#!/usr/bin/env python3
"""Convert MediaPipe's face landmark and BlazeFace (short range) TFLite models to ONNX.

The two networks ship inside the PyPI wheel ``mediapipe==0.10.14`` (Apache-2.0):

* ``mediapipe/modules/face_landmark/face_landmark.tflite``
    input ``input_1`` 1x192x192x3 float32, RGB in [0, 1];
    outputs ``conv2d_21`` 1x1x1x1404 (468 points x (x, y, z), 192-px crop pixels)
    and ``conv2d_31`` 1x1x1x1 (face-presence logit).
* ``mediapipe/modules/face_detection/face_detection_short_range.tflite``
    input ``input`` 1x128x128x3 float32, RGB in [-1, 1];
    outputs ``regressors`` 1x896x16 and ``classificators`` 1x896x1 (logits).

This is a small, self-contained converter written for exactly these two graphs: it reads the
TFLite flatbuffer with the ``tflite`` schema package, walks the single subgraph op by op and
emits plain ONNX (opset 13) with the ``onnx`` package.  It does not use TensorFlow or tf2onnx.

Supported TFLite builtin ops (anything else aborts the conversion):

    DEQUANTIZE         only of constant float16 tensors: folded into float32 initializers
    CONV_2D            -> Conv (weights OHWI -> OIHW), + fused activation
    DEPTHWISE_CONV_2D  -> Conv with group = C (weights 1HW(C*M) -> (C*M)1HW), + fused activation
    ADD                -> Add of two activations of equal shape, + fused activation
    PRELU              -> PRelu (slope (1,1,C) -> (C,1,1))
    RELU               -> Relu
    MAX_POOL_2D        -> MaxPool, + fused activation
    PAD                -> Pad (constant 0; NHWC paddings reordered to NCHW)
    RESHAPE            -> Transpose back to NHWC (for 4-D inputs), then Reshape
    CONCATENATION      -> Concat (axis remapped when all inputs are NCHW, else done in NHWC)

    Fused activations supported: NONE, RELU (Relu), RELU6 (Clip 0..6), RELU_N1_TO_1 (Clip -1..1).

Ops used:  face_landmark: DEQUANTIZE, CONV_2D, DEPTHWISE_CONV_2D, ADD, PRELU, MAX_POOL_2D, PAD.
           face_detection_short_range: DEQUANTIZE, CONV_2D, DEPTHWISE_CONV_2D, ADD, RELU,
           MAX_POOL_2D, PAD, RESHAPE, CONCATENATION.

Layout: the ONNX files keep NHWC at the boundary (input ``input`` 1xHxWx3) and transpose to NCHW
right after the input; all 4-D activations are NCHW inside.  TFLite SAME padding is turned into
explicit pads computed from the static shapes (the odd pixel goes to the bottom/right, as in
TFLite).  Every produced shape is checked against the TFLite tensor's shape.

ONNX interface:
    face_landmark.onnx:              input [1,192,192,3] -> landmarks [1,1404], face_flag [1,1]
    face_detection_short_range.onnx: input [1,128,128,3] -> regressors [1,896,16],
                                                            classificators [1,896,1]
All outputs are raw (no sigmoid), exactly as the TFLite models give them.

Usage:
    python convert_mediapipe.py WHEEL [--out-dir DIR] [--verify] [--fixtures DIR]
                                [--astronaut PNG --astronaut-pts PTS]

``--verify`` (needs ai-edge-litert, onnxruntime, Pillow) runs the original TFLite with LiteRT and
the ONNX with onnxruntime on random inputs and on real inputs made from the astronaut photo, and
prints the max abs differences.  ``--fixtures DIR`` (needs LiteRT and Pillow) writes
mesh_input.png / mesh_expected.json and detect_input.png / detect_expected.json there.
"""

import argparse
import hashlib
import json
import math
import os
import sys
import zipfile

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

import tflite
from tflite.ActivationFunctionType import ActivationFunctionType
from tflite.BuiltinOperator import BuiltinOperator
from tflite.Padding import Padding
from tflite.TensorType import TensorType

OPSET = 13
IR_VERSION = 8  # the IR version that goes with opset 13 (ONNX 1.8+ readers)

MODELS = {
    "face_landmark": {
        "wheel_path": "mediapipe/modules/face_landmark/face_landmark.tflite",
        "inputs": {"input_1": "input"},
        # tflite output name -> (onnx name, final shape)
        "outputs": {"conv2d_21": ("landmarks", [1, 1404]), "conv2d_31": ("face_flag", [1, 1])},
    },
    "face_detection_short_range": {
        "wheel_path": "mediapipe/modules/face_detection/face_detection_short_range.tflite",
        "inputs": {"input": "input"},
        "outputs": {
            "regressors": ("regressors", [1, 896, 16]),
            "classificators": ("classificators", [1, 896, 1]),
        },
    },
}
LICENSE_PATH = "mediapipe-0.10.14.dist-info/LICENSE"

OP_NAMES = {v: k for k, v in vars(BuiltinOperator).items() if not k.startswith("_")}
ACT_NAMES = {v: k for k, v in vars(ActivationFunctionType).items() if not k.startswith("_")}
NHWC_TO_NCHW = [0, 3, 1, 2]
NCHW_TO_NHWC = [0, 2, 3, 1]


class ConversionError(RuntimeError):
    pass


def fail(msg):
    raise ConversionError(msg)


def sha256_bytes(data):
    return hashlib.sha256(data).hexdigest()


def sha256_file(path):
    with open(path, "rb") as f:
        return sha256_bytes(f.read())


# --------------------------------------------------------------------------------------------
# TFLite reading


class TfliteGraph:
    def __init__(self, data):
        self.data = data
        self.model = tflite.Model.GetRootAsModel(data, 0)
        if self.model.SubgraphsLength() != 1:
            fail(f"expected 1 subgraph, found {self.model.SubgraphsLength()}")
        self.g = self.model.Subgraphs(0)

    def tensor(self, i):
        return self.g.Tensors(i)

    def name(self, i):
        return self.tensor(i).Name().decode()

    def shape(self, i):
        t = self.tensor(i)
        return [int(d) for d in t.ShapeAsNumpy()] if t.ShapeLength() else []

    def ttype(self, i):
        return self.tensor(i).Type()

    def constant(self, i):
        """The tensor's constant data as a numpy array, or None for an activation."""
        t = self.tensor(i)
        buf = self.model.Buffers(t.Buffer())
        if buf.DataLength() > 0:
            raw = buf.DataAsNumpy().tobytes()
        elif buf.Offset() > 1:
            raw = self.data[buf.Offset(): buf.Offset() + buf.Size()]
        else:
            return None
        dtypes = {
            TensorType.FLOAT32: np.float32,
            TensorType.FLOAT16: np.float16,
            TensorType.INT32: np.int32,
            TensorType.INT64: np.int64,
        }
        if t.Type() not in dtypes:
            fail(f"constant tensor {self.name(i)} has unsupported type {t.Type()}")
        return np.frombuffer(raw, dtype=dtypes[t.Type()]).reshape(self.shape(i)).copy()

    def ops(self):
        for k in range(self.g.OperatorsLength()):
            op = self.g.Operators(k)
            oc = self.model.OperatorCodes(op.OpcodeIndex())
            code = max(oc.BuiltinCode(), oc.DeprecatedBuiltinCode())
            if code == BuiltinOperator.CUSTOM:
                fail(f"op {k}: custom op {oc.CustomCode()} not supported")
            yield k, code, op

    def op_counts(self):
        counts = {}
        for _, code, _ in self.ops():
            n = OP_NAMES.get(code, str(code))
            counts[n] = counts.get(n, 0) + 1
        return counts


def options(op, cls):
    table = op.BuiltinOptions()
    if table is None:
        fail(f"missing builtin options for {cls.__name__}")
    o = cls()
    o.Init(table.Bytes, table.Pos)
    return o


# --------------------------------------------------------------------------------------------
# ONNX building


class OnnxBuilder:
    def __init__(self, reserved):
        self.nodes = []
        self.inits = []
        self.used = set(reserved)
        self.counter = 0

    def fresh(self, base):
        base = "".join(c if (c.isalnum() or c in "_/.:-") else "_" for c in base)
        name = base
        while name in self.used:
            self.counter += 1
            name = f"{base}__{self.counter}"
        self.used.add(name)
        return name

    def init(self, base, array):
        name = self.fresh(base)
        # (not np.ascontiguousarray: it turns a 0-d scalar into shape (1,), which tract rejects)
        self.inits.append(numpy_helper.from_array(np.array(array, order="C", copy=True), name))
        return name

    def node(self, op_type, inputs, base, out=None, **attrs):
        out = out or self.fresh(base)
        self.nodes.append(helper.make_node(op_type, inputs, [out], name=self.fresh("n_" + base), **attrs))
        return out


def same_pads(in_size, k, stride, dilation):
    out = (in_size + stride - 1) // stride
    eff_k = (k - 1) * dilation + 1
    total = max((out - 1) * stride + eff_k - in_size, 0)
    return total // 2, total - total // 2  # TFLite: the extra pixel goes after (bottom/right)


def conv_out(in_size, k, stride, dilation, before, after):
    eff_k = (k - 1) * dilation + 1
    return (in_size + before + after - eff_k) // stride + 1


class Converter:
    def __init__(self, graph, spec):
        self.tg = graph
        self.spec = spec
        self.b = OnnxBuilder(list(spec["inputs"].values()) + [v[0] for v in spec["outputs"].values()])
        self.consts = {}  # tflite tensor index -> numpy constant (float32 after dequantize folding)
        self.vals = {}  # tflite tensor index -> (onnx value name, layout 'NCHW' | 'plain')
        self.clip_bounds = {}

    # -- helpers --------------------------------------------------------------------------
    def const(self, i):
        if i in self.consts:
            return self.consts[i]
        c = self.tg.constant(i)
        if c is not None:
            self.consts[i] = c
        return c

    def act(self, i):
        """ONNX value of an activation tensor, with its layout."""
        if i not in self.vals:
            if self.const(i) is not None:
                fail(f"tensor {self.tg.name(i)} is a constant where an activation was expected")
            fail(f"tensor {self.tg.name(i)} used before it was produced")
        return self.vals[i]

    def act_nchw(self, i):
        name, layout = self.act(i)
        if layout != "NCHW":
            fail(f"tensor {self.tg.name(i)} expected as a 4-D NCHW activation")
        return name

    def act_plain(self, i):
        """The activation in TFLite's own layout (NHWC for 4-D)."""
        name, layout = self.act(i)
        if layout == "NCHW":
            name = self.b.node("Transpose", [name], self.tg.name(i) + "_nhwc", perm=NCHW_TO_NHWC)
        return name

    def check_float(self, i):
        if self.tg.ttype(i) != TensorType.FLOAT32:
            fail(f"tensor {self.tg.name(i)} has type {self.tg.ttype(i)}, only float32 activations are supported")
        q = self.tg.tensor(i).Quantization()
        if q is not None and q.ScaleLength() > 0:
            fail(f"tensor {self.tg.name(i)} is quantized")

    def set_out(self, i, name, layout):
        self.check_float(i)
        self.vals[i] = (name, layout)

    def fused(self, value, act, base):
        if act == ActivationFunctionType.NONE:
            return value
        if act == ActivationFunctionType.RELU:
            return self.b.node("Relu", [value], base + "_relu")
        if act in (ActivationFunctionType.RELU6, ActivationFunctionType.RELU_N1_TO_1):
            lo, hi = (0.0, 6.0) if act == ActivationFunctionType.RELU6 else (-1.0, 1.0)
            if (lo, hi) not in self.clip_bounds:
                self.clip_bounds[(lo, hi)] = (
                    self.b.init(f"clip_min_{lo:g}", np.array(lo, np.float32)),
                    self.b.init(f"clip_max_{hi:g}", np.array(hi, np.float32)),
                )
            mn, mx = self.clip_bounds[(lo, hi)]
            return self.b.node("Clip", [value, mn, mx], base + "_clip")
        fail(f"fused activation {ACT_NAMES.get(act, act)} not supported")

    def spatial_pads(self, padding, in_hw, k_hw, strides, dil, out_hw, what):
        if padding == Padding.VALID:
            pads = [(0, 0), (0, 0)]
        elif padding == Padding.SAME:
            pads = [same_pads(in_hw[d], k_hw[d], strides[d], dil[d]) for d in range(2)]
        else:
            fail(f"{what}: unknown padding {padding}")
        got = [conv_out(in_hw[d], k_hw[d], strides[d], dil[d], *pads[d]) for d in range(2)]
        if got != list(out_hw):
            fail(f"{what}: computed output {got} != tflite {out_hw}")
        return [pads[0][0], pads[1][0], pads[0][1], pads[1][1]]

    # -- ops ------------------------------------------------------------------------------
    def op_dequantize(self, op, ins, outs):
        c = self.const(ins[0])
        if c is None:
            fail("DEQUANTIZE of a non-constant tensor is not supported")
        if self.tg.ttype(ins[0]) != TensorType.FLOAT16:
            fail(f"DEQUANTIZE of type {self.tg.ttype(ins[0])} not supported (float16 only)")
        self.consts[outs[0]] = c.astype(np.float32)

    def op_conv(self, op, ins, outs, depthwise):
        x, w_i = ins[0], ins[1]
        b_i = ins[2] if len(ins) > 2 else -1
        cls = tflite.DepthwiseConv2DOptions if depthwise else tflite.Conv2DOptions
        o = options(op, cls)
        w = self.const(w_i)
        if w is None:
            fail("conv with non-constant weights")
        base = self.tg.name(outs[0])
        n, h, wd, c = self.tg.shape(x)
        on, oh, ow, oc = self.tg.shape(outs[0])
        if depthwise:
            if w.shape[0] != 1:
                fail(f"depthwise weights of shape {w.shape}")
            kh, kw, cm = w.shape[1], w.shape[2], w.shape[3]
            mult = o.DepthMultiplier()
            if cm != c * mult or oc != cm:
                fail(f"depthwise channels: in {c}, weights {w.shape}, multiplier {mult}, out {oc}")
            # 1 x KH x KW x (C*M)  ->  (C*M) x 1 x KH x KW
            w_onnx = np.transpose(w, (3, 0, 1, 2))
            group = c
        else:
            oc_w, kh, kw, ic = w.shape
            if ic != c or oc_w != oc:
                fail(f"conv channels: in {c}, weights {w.shape}, out {oc}")
            w_onnx = np.transpose(w, (0, 3, 1, 2))  # OHWI -> OIHW
            group = 1
        strides = [o.StrideH(), o.StrideW()]
        dil = [o.DilationHFactor(), o.DilationWFactor()]
        pads = self.spatial_pads(o.Padding(), [h, wd], [kh, kw], strides, dil, [oh, ow], base)
        inputs = [self.act_nchw(x), self.b.init(self.tg.name(w_i), w_onnx.astype(np.float32))]
        if b_i >= 0:
            bias = self.const(b_i)
            if bias is None or bias.shape != (oc,):
                fail(f"{base}: bias must be a constant of shape ({oc},)")
            inputs.append(self.b.init(self.tg.name(b_i), bias.astype(np.float32)))
        y = self.b.node(
            "Conv", inputs, base + ("_dwconv" if depthwise else "_conv"),
            kernel_shape=[kh, kw], strides=strides, dilations=dil, pads=pads, group=group,
        )
        self.set_out(outs[0], self.fused(y, o.FusedActivationFunction(), base), "NCHW")

    def op_add(self, op, ins, outs):
        o = options(op, tflite.AddOptions)
        (na, la), (nb, lb) = self.act(ins[0]), self.act(ins[1])
        if self.tg.shape(ins[0]) != self.tg.shape(ins[1]) or la != lb:
            fail("ADD supports only two activations of identical shape and layout")
        base = self.tg.name(outs[0])
        y = self.b.node("Add", [na, nb], base + "_add")
        self.set_out(outs[0], self.fused(y, o.FusedActivationFunction(), base), la)

    def op_prelu(self, op, ins, outs):
        name = self.act_nchw(ins[0])
        alpha = self.const(ins[1])
        if alpha is None:
            fail("PRELU with non-constant alpha")
        c = self.tg.shape(ins[0])[3]
        if alpha.size == c and alpha.shape[-1] == c:
            slope = alpha.reshape(c, 1, 1)
        elif alpha.size == 1:
            slope = alpha.reshape(1, 1, 1)
        else:
            fail(f"PRELU alpha of shape {alpha.shape} for {c} channels not supported")
        base = self.tg.name(outs[0])
        s = self.b.init(self.tg.name(ins[1]), slope.astype(np.float32))
        self.set_out(outs[0], self.b.node("PRelu", [name, s], base + "_prelu"), "NCHW")

    def op_relu(self, op, ins, outs):
        name, layout = self.act(ins[0])
        self.set_out(outs[0], self.b.node("Relu", [name], self.tg.name(outs[0]) + "_relu"), layout)

    def op_maxpool(self, op, ins, outs):
        o = options(op, tflite.Pool2DOptions)
        _, h, w, _ = self.tg.shape(ins[0])
        _, oh, ow, _ = self.tg.shape(outs[0])
        base = self.tg.name(outs[0])
        k = [o.FilterHeight(), o.FilterWidth()]
        strides = [o.StrideH(), o.StrideW()]
        # ONNX MaxPool pads count as -inf, as TFLite's SAME pooling ignores out-of-image cells.
        pads = self.spatial_pads(o.Padding(), [h, w], k, strides, [1, 1], [oh, ow], base)
        y = self.b.node("MaxPool", [self.act_nchw(ins[0])], base + "_maxpool",
                        kernel_shape=k, strides=strides, pads=pads)
        self.set_out(outs[0], self.fused(y, o.FusedActivationFunction(), base), "NCHW")

    def op_pad(self, op, ins, outs):
        p = self.const(ins[1])
        if p is None:
            fail("PAD with non-constant paddings")
        name, layout = self.act(ins[0])
        p = p.astype(np.int64).reshape(-1, 2)
        if layout == "NCHW":
            if p.shape[0] != 4:
                fail("PAD of a 4-D tensor needs 4x2 paddings")
            p = p[NHWC_TO_NCHW]
        pads = np.concatenate([p[:, 0], p[:, 1]])
        base = self.tg.name(outs[0])
        pi = self.b.init(self.tg.name(ins[1]) + "_onnx", pads)
        cv = self.b.init(base + "_value", np.array(0.0, np.float32))
        self.set_out(outs[0], self.b.node("Pad", [name, pi, cv], base + "_pad", mode="constant"), layout)

    def op_reshape(self, op, ins, outs):
        src = self.act_plain(ins[0])  # 4-D NCHW goes back to NHWC first: same order as TFLite
        shape = self.tg.shape(outs[0])
        if np.prod(shape) != np.prod(self.tg.shape(ins[0])):
            fail("RESHAPE changes the element count")
        base = self.tg.name(outs[0])
        s = self.b.init(base + "_shape", np.array(shape, np.int64))
        y = self.b.node("Reshape", [src, s], base + "_reshape")
        if len(shape) == 4:
            y = self.b.node("Transpose", [y], base + "_nchw", perm=NHWC_TO_NCHW)
            self.set_out(outs[0], y, "NCHW")
        else:
            self.set_out(outs[0], y, "plain")

    def op_concat(self, op, ins, outs):
        o = options(op, tflite.ConcatenationOptions)
        rank = len(self.tg.shape(outs[0]))
        axis = o.Axis() % rank
        layouts = {self.act(i)[1] for i in ins}
        base = self.tg.name(outs[0])
        if layouts == {"NCHW"}:
            names = [self.act_nchw(i) for i in ins]
            axis, layout = NHWC_TO_NCHW.index(axis), "NCHW"
        else:
            names = [self.act_plain(i) for i in ins]
            layout = "plain"
            if rank == 4:
                fail("CONCATENATION of mixed-layout 4-D tensors not supported")
        y = self.b.node("Concat", names, base + "_concat", axis=axis)
        self.set_out(outs[0], self.fused(y, o.FusedActivationFunction(), base), layout)

    # -- driver ---------------------------------------------------------------------------
    def convert(self, model_name):
        tg, b = self.tg, self.b
        graph_inputs, graph_outputs = [], []
        for i in tg.g.InputsAsNumpy():
            tname = tg.name(i)
            if tname not in self.spec["inputs"]:
                fail(f"unexpected graph input {tname}")
            self.check_float(i)
            shape = tg.shape(i)
            oname = self.spec["inputs"][tname]
            graph_inputs.append(helper.make_tensor_value_info(oname, TensorProto.FLOAT, shape))
            if len(shape) == 4:
                self.vals[i] = (b.node("Transpose", [oname], tname + "_nchw", perm=NHWC_TO_NCHW), "NCHW")
            else:
                self.vals[i] = (oname, "plain")

        handlers = {
            BuiltinOperator.DEQUANTIZE: self.op_dequantize,
            BuiltinOperator.CONV_2D: lambda op, i, o: self.op_conv(op, i, o, False),
            BuiltinOperator.DEPTHWISE_CONV_2D: lambda op, i, o: self.op_conv(op, i, o, True),
            BuiltinOperator.ADD: self.op_add,
            BuiltinOperator.PRELU: self.op_prelu,
            BuiltinOperator.RELU: self.op_relu,
            BuiltinOperator.MAX_POOL_2D: self.op_maxpool,
            BuiltinOperator.PAD: self.op_pad,
            BuiltinOperator.RESHAPE: self.op_reshape,
            BuiltinOperator.CONCATENATION: self.op_concat,
        }
        for k, code, op in tg.ops():
            if code not in handlers:
                fail(f"op {k}: TFLite op {OP_NAMES.get(code, code)} is not supported by this converter")
            ins = [int(t) for t in op.InputsAsNumpy()]
            outs = [int(t) for t in op.OutputsAsNumpy()]
            if len(outs) != 1:
                fail(f"op {k}: {len(outs)} outputs")
            try:
                handlers[code](op, ins, outs)
            except ConversionError as e:
                raise ConversionError(f"op {k} ({OP_NAMES.get(code)}, {tg.name(outs[0])}): {e}") from None

        for i in tg.g.OutputsAsNumpy():
            tname = tg.name(i)
            if tname not in self.spec["outputs"]:
                fail(f"unexpected graph output {tname}")
            oname, oshape = self.spec["outputs"][tname]
            if np.prod(oshape) != np.prod(tg.shape(i)):
                fail(f"output {tname}: {tg.shape(i)} cannot become {oshape}")
            src = self.act_plain(i)
            s = b.init(oname + "_shape", np.array(oshape, np.int64))
            b.node("Reshape", [src, s], oname, out=oname)
            graph_outputs.append(helper.make_tensor_value_info(oname, TensorProto.FLOAT, oshape))

        graph = helper.make_graph(b.nodes, model_name, graph_inputs, graph_outputs, initializer=b.inits)
        model = helper.make_model(
            graph,
            opset_imports=[helper.make_opsetid("", OPSET)],
            producer_name="facefuse convert_mediapipe.py",
            producer_version="1",
            doc_string=f"Converted from MediaPipe 0.10.14 {self.spec['wheel_path']} "
                       "(Copyright The MediaPipe Authors, Apache-2.0); format conversion only.",
        )
        model.ir_version = IR_VERSION
        model = onnx.shape_inference.infer_shapes(model, strict_mode=True)
        onnx.checker.check_model(model, full_check=True)
        return model


def convert_tflite(data, model_name):
    graph = TfliteGraph(data)
    return Converter(graph, MODELS[model_name]).convert(model_name), graph.op_counts()


# --------------------------------------------------------------------------------------------
# Verification and fixtures


def litert_run(tflite_bytes, x):
    from ai_edge_litert.interpreter import Interpreter

    it = Interpreter(model_content=tflite_bytes)
    it.allocate_tensors()
    it.set_tensor(it.get_input_details()[0]["index"], x)
    it.invoke()
    return {d["name"]: it.get_tensor(d["index"]).copy() for d in it.get_output_details()}


def ort_run(onnx_bytes, x):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    sess = ort.InferenceSession(onnx_bytes, so, providers=["CPUExecutionProvider"])
    names = [o.name for o in sess.get_outputs()]
    return dict(zip(names, sess.run(None, {"input": x})))


def compare(model_name, tflite_bytes, onnx_bytes, x):
    ref = litert_run(tflite_bytes, x)
    got = ort_run(onnx_bytes, x)
    diffs = {}
    for tname, (oname, oshape) in MODELS[model_name]["outputs"].items():
        r = ref[tname].reshape(oshape)
        diffs[oname] = float(np.max(np.abs(r - got[oname]))), float(np.max(np.abs(r)))
    return diffs, ref


def read_pts(path):
    lines = open(path).read().split("{")[1].split("}")[0].split()
    pts = np.array([float(v) for v in lines]).reshape(-1, 2)
    return pts - 1.0  # 1-based -> 0-based pixel coordinates


def mesh_input_image(png, pts_path):
    """192x192 crop: square of 1.5x the larger side of the landmarks' bounding box, centred."""
    from PIL import Image

    img = Image.open(png).convert("RGB")
    pts = read_pts(pts_path)
    lo, hi = pts.min(0), pts.max(0)
    cx, cy = (lo + hi) / 2
    side = 1.5 * float(max(hi - lo))
    box = tuple(int(round(v)) for v in (cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2))
    return img.crop(box).resize((192, 192), Image.BILINEAR), box


def detect_input_image(png):
    from PIL import Image

    return Image.open(png).convert("RGB").resize((128, 128), Image.BILINEAR)


def mesh_tensor(img):
    return (np.asarray(img, np.float32) / 255.0)[None]


def detect_tensor(img):
    return (np.asarray(img, np.float32) / 127.5 - 1.0)[None]


def r6(v):
    return float(f"{float(v):.6g}")


def verify(tfl, onx, args):
    rng = np.random.default_rng(20240508)
    results = {}
    for model_name in MODELS:
        print(f"== {model_name}")
        res = []
        for seed in range(3):
            shape = [1, 192, 192, 3] if model_name == "face_landmark" else [1, 128, 128, 3]
            lo = 0.0 if model_name == "face_landmark" else -1.0
            x = rng.uniform(lo, 1.0, size=shape).astype(np.float32)
            d, _ = compare(model_name, tfl[model_name], onx[model_name], x)
            print(f"  random #{seed}: " + ", ".join(f"{k} max|diff| {v[0]:.3g} (max|ref| {v[1]:.4g})" for k, v in d.items()))
            res.append(d)
        if args.astronaut:
            if model_name == "face_landmark":
                img, box = mesh_input_image(args.astronaut, args.astronaut_pts)
                x = mesh_tensor(img)
                desc = f"astronaut crop {box}"
            else:
                x = detect_tensor(detect_input_image(args.astronaut))
                desc = "astronaut whole photo"
            d, ref = compare(model_name, tfl[model_name], onx[model_name], x)
            print(f"  {desc}: " + ", ".join(f"{k} max|diff| {v[0]:.3g} (max|ref| {v[1]:.4g})" for k, v in d.items()))
            if model_name == "face_landmark":
                print(f"    face_flag logit {float(ref['conv2d_31'].ravel()[0]):.4f}")
            else:
                c = ref["classificators"].ravel()
                print(f"    best classificator logit {c.max():.4f} at anchor {int(c.argmax())}")
            res.append(d)
        worst = {k: max(r[k][0] for r in res) for k in res[0]}
        print("  worst: " + ", ".join(f"{k} {v:.3g}" for k, v in worst.items()))
        results[model_name] = worst
    if results["face_landmark"]["landmarks"] >= 0.05:
        fail(f"landmark difference {results['face_landmark']['landmarks']} >= 0.05 px")
    return results


def write_fixtures(tfl, args):
    if not args.astronaut:
        fail("--fixtures needs --astronaut and --astronaut-pts")
    os.makedirs(args.fixtures, exist_ok=True)
    img, _ = mesh_input_image(args.astronaut, args.astronaut_pts)
    p = os.path.join(args.fixtures, "mesh_input.png")
    img.save(p, optimize=True)
    from PIL import Image

    img = Image.open(p).convert("RGB")  # exactly what the file holds
    ref = litert_run(tfl["face_landmark"], mesh_tensor(img))
    out = {
        "landmarks": [r6(v) for v in ref["conv2d_21"].ravel()],
        "face_flag": r6(ref["conv2d_31"].ravel()[0]),
    }
    with open(os.path.join(args.fixtures, "mesh_expected.json"), "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")

    img = detect_input_image(args.astronaut)
    p = os.path.join(args.fixtures, "detect_input.png")
    img.save(p, optimize=True)
    img = Image.open(p).convert("RGB")
    ref = litert_run(tfl["face_detection_short_range"], detect_tensor(img))
    cls = ref["classificators"].reshape(896)
    reg = ref["regressors"].reshape(896, 16)
    top = [int(i) for i in np.argsort(-cls, kind="stable")[:20]]
    out = {
        "regressors": [[r6(v) for v in reg[i]] for i in top],
        "anchors": top,
        "classificators": [r6(v) for v in cls],
    }
    with open(os.path.join(args.fixtures, "detect_expected.json"), "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    print(f"fixtures written to {args.fixtures}")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("wheel", help="mediapipe-0.10.14-*.whl")
    ap.add_argument("--out-dir", default=here)
    ap.add_argument("--verify", action="store_true", help="compare LiteRT and onnxruntime")
    ap.add_argument("--fixtures", help="write test fixtures (LiteRT outputs) to this folder")
    ap.add_argument("--astronaut", help="astronaut.png for the real-image checks and fixtures")
    ap.add_argument("--astronaut-pts", help="astronaut.pts (1-based iBUG 68 points)")
    args = ap.parse_args()

    print(f"wheel {os.path.basename(args.wheel)} sha256 {sha256_file(args.wheel)}")
    tfl, onx = {}, {}
    with zipfile.ZipFile(args.wheel) as z:
        for model_name, spec in MODELS.items():
            tfl[model_name] = z.read(spec["wheel_path"])
        license_text = z.read(LICENSE_PATH)
    print(f"{LICENSE_PATH} sha256 {sha256_bytes(license_text)}")
    for model_name, data in tfl.items():
        model, counts = convert_tflite(data, model_name)
        onx[model_name] = model.SerializeToString()
        path = os.path.join(args.out_dir, model_name + ".onnx")
        with open(path, "wb") as f:
            f.write(onx[model_name])
        used = {}
        for n in model.graph.node:
            used[n.op_type] = used.get(n.op_type, 0) + 1
        print(f"{MODELS[model_name]['wheel_path']}: {len(data)} bytes, sha256 {sha256_bytes(data)}")
        print(f"  tflite ops: {dict(sorted(counts.items()))}")
        print(f"  -> {path}: {len(onx[model_name])} bytes, sha256 {sha256_bytes(onx[model_name])}")
        print(f"  onnx ops: {dict(sorted(used.items()))}")

    if args.verify:
        try:
            import ai_edge_litert.interpreter  # noqa: F401
        except ImportError:
            print("--verify: ai_edge_litert is not importable; skipping verification")
        else:
            verify(tfl, onx, args)
    if args.fixtures:
        write_fixtures(tfl, args)


if __name__ == "__main__":
    try:
        main()
    except ConversionError as e:
        sys.exit(f"conversion failed: {e}")
