#!/usr/bin/env python3
"""Convert a float TFLite model to ONNX (opset 13) for omokage.

Usage: python3 convert_tflite.py IN.tflite OUT.onnx

Written for MediaPipe's face detector (face_detection_short_range), face mesh
(face_landmark), selfie_segmentation and iris_landmark, as shipped in the PyPI
wheel mediapipe==0.10.14.  Needs only the PyPI packages `tflite` (flatbuffer
reader), `onnx` and `numpy`.  See convert_tflite.md for what the models expect.

* The ONNX model keeps the TFLite boundary: inputs and outputs have the TFLite
  names, shapes (NHWC) and float32 type.  Inside, 4-D activations are NCHW;
  transposes are inserted only where a layout-bound op (RESHAPE, outputs) needs it.
* float16 / int8 / uint8 constant weights (DEQUANTIZE of a constant, or a
  quantized constant fed to a float op) are turned into float32 initializers.
* Only one subgraph, static shapes, float32 activations.  Anything else, or an
  op not listed in OPS below, stops the conversion: exit status 2 and a message
  naming the op.  Other failures exit with status 1.
* The output is deterministic: the same input file gives the same bytes.
"""

import hashlib
import os
import sys

import numpy as np
import onnx
import tflite
from onnx import TensorProto, helper, numpy_helper

OPSET = 13
IR_VERSION = 8  # the IR version that goes with opset 13; fixed so output bytes do not depend on the onnx package

OP_NAMES = {v: k for k, v in vars(tflite.BuiltinOperator).items() if not k.startswith("_")}
TYPE_NAMES = {v: k for k, v in vars(tflite.TensorType).items() if not k.startswith("_")}
NP_TYPES = {
    tflite.TensorType.FLOAT32: np.float32, tflite.TensorType.FLOAT16: np.float16,
    tflite.TensorType.INT32: np.int32, tflite.TensorType.INT64: np.int64,
    tflite.TensorType.INT8: np.int8, tflite.TensorType.UINT8: np.uint8,
    tflite.TensorType.INT16: np.int16, tflite.TensorType.BOOL: np.bool_,
}
TO_NCHW = (0, 3, 1, 2)  # NHWC -> NCHW permutation; position i of NCHW holds NHWC axis TO_NCHW[i]
TO_NHWC = (0, 2, 3, 1)


class Unsupported(Exception):
    pass


def options(op, cls):
    """The builtin options table of `op`, read as the tflite class `cls`."""
    table = op.BuiltinOptions()
    o = cls()
    if table is None:
        raise Unsupported(f"{cls.__name__} missing")
    o.Init(table.Bytes, table.Pos)
    return o


def same_pads(in_hw, kernel, stride, dilation, padding, out_hw):
    """ONNX pads [top, left, bottom, right] for TFLite SAME/VALID; checks the output size."""
    begin, end = [], []
    for i, k, s, d, o in zip(in_hw, kernel, stride, dilation, out_hw):
        k_eff = (k - 1) * d + 1
        if padding == tflite.Padding.VALID:
            want, total = (i - k_eff) // s + 1, 0
        else:
            want = -(-i // s)
            total = max((want - 1) * s + k_eff - i, 0)
        if want != o:
            raise ValueError(f"output size {o} does not match {padding=} (expected {want})")
        begin.append(total // 2)
        end.append(total - total // 2)
    return begin + end


class Converter:
    def __init__(self, data):
        self.data = data
        if len(data) < 8 or data[4:8] != b"TFL3":
            raise ValueError("not a TFLite model (no TFL3 flatbuffer identifier)")
        self.m = tflite.Model.GetRootAs(data, 0)
        if self.m.SubgraphsLength() != 1:
            raise Unsupported(f"{self.m.SubgraphsLength()} subgraphs (only 1 is supported)")
        self.g = self.m.Subgraphs(0)
        self.nodes, self.inits = [], []
        self.taken = set()
        self.consts = {}  # tensor index -> float32/int ndarray, folded at conversion time
        self.plain = {}   # tensor index -> ONNX name of the value in the TFLite layout
        self.nchw = {}    # tensor index -> ONNX name of the value as NCHW (4-D only)
        self.pname = {}   # tensor index -> reserved ONNX name for the TFLite-layout value
        for t in range(self.g.TensorsLength()):
            self.pname[t] = self.fresh(self.g.Tensors(t).Name().decode() or f"t{t}")

    # ---- names, tensors, constants -------------------------------------------------
    def fresh(self, base):
        name, n = base, 1
        while name in self.taken:
            name, n = f"{base}__{n}", n + 1
        self.taken.add(name)
        return name

    def shape(self, t):
        tt = self.g.Tensors(t)
        return [int(d) for d in tt.ShapeAsNumpy()] if tt.ShapeLength() else []

    def raw_const(self, t):
        """The constant data of tensor t as stored (no dequantization), or None."""
        tt = self.g.Tensors(t)
        b = self.m.Buffers(tt.Buffer())
        if b is None:
            return None
        if tt.Sparsity() is not None:
            raise Unsupported(f"sparse constant {self.pname[t]!r} (DENSIFY)")
        if b.DataLength() > 0:
            raw = b.DataAsNumpy().tobytes()
        elif hasattr(b, "Offset") and b.Offset() > 1:
            raw = self.data[b.Offset():b.Offset() + b.Size()]
        else:
            return None
        if tt.Type() not in NP_TYPES:
            raise Unsupported(f"constant of type {TYPE_NAMES.get(tt.Type())}")
        return np.frombuffer(raw, dtype=NP_TYPES[tt.Type()]).reshape(self.shape(t))

    def const(self, t):
        """Tensor t as a numpy constant; float16 and quantized integers become float32."""
        if t in self.consts:
            return self.consts[t]
        a = self.raw_const(t)
        if a is None:
            raise Unsupported(f"tensor {self.pname[t]!r} must be a constant")
        tt = self.g.Tensors(t)
        q = tt.Quantization()
        if a.dtype == np.float16:
            a = a.astype(np.float32)
        elif q is not None and q.ScaleLength() > 0 and a.dtype in (np.int8, np.uint8, np.int16):
            scale = q.ScaleAsNumpy().astype(np.float32)
            zp = q.ZeroPointAsNumpy().astype(np.float32) if q.ZeroPointLength() else np.zeros_like(scale)
            if scale.size > 1:  # per-channel
                bshape = [1] * a.ndim
                bshape[q.QuantizedDimension()] = scale.size
                scale, zp = scale.reshape(bshape), zp.reshape(bshape)
            a = ((a.astype(np.float32) - zp) * scale).astype(np.float32)
        self.consts[t] = a
        return a

    def is_const(self, t):
        return t in self.consts or self.raw_const(t) is not None

    def init(self, base, array):
        name = self.fresh(base)
        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(array), name))
        return name

    def emit(self, op_type, inputs, out, **attrs):
        """Node writing to the already-reserved name `out`."""
        self.nodes.append(helper.make_node(op_type, inputs, [out], name=out, **attrs))
        return out

    # ---- layouts ---------------------------------------------------------------------
    def value(self, t, layout):
        """ONNX name of tensor t in `layout` ('plain' or 'nchw'), adding a transpose if needed."""
        if layout == "nchw" and len(self.shape(t)) != 4:
            layout = "plain"
        table = self.nchw if layout == "nchw" else self.plain
        if t in table:
            return table[t]
        if self.is_const(t):
            a = self.const(t)
            if layout == "nchw":
                a = a.transpose(TO_NCHW)
            table[t] = self.init(self.pname[t] + ("__nchw" if layout == "nchw" else ""), a)
        elif layout == "nchw":
            table[t] = self.emit("Transpose", [self.plain[t]], self.fresh(self.pname[t] + "__nchw"), perm=TO_NCHW)
        else:
            if t not in self.nchw:
                raise ValueError(f"tensor {self.pname[t]!r} is used before it is computed")
            table[t] = self.emit("Transpose", [self.nchw[t]], self.pname[t], perm=TO_NHWC)
        return table[t]

    def layout_of(self, ts, out):
        """NCHW if the output is 4-D and some computed input already exists as NCHW."""
        if len(self.shape(out)) == 4 and any(t in self.nchw for t in ts if t >= 0 and not self.is_const(t)):
            return "nchw"
        return "plain"

    def broadcast_const(self, t, layout):
        """A constant operand of an elementwise op, reshaped/transposed to broadcast in `layout`."""
        a = self.const(t)
        if layout == "nchw":
            if a.ndim > 4:
                raise Unsupported("broadcast of a constant of rank > 4")
            a = a.reshape((1,) * (4 - a.ndim) + a.shape).transpose(TO_NCHW)
        return self.init(self.pname[t] + ("__nchw" if layout == "nchw" else ""), a)

    def operand(self, t, layout):
        if self.is_const(t):
            return self.broadcast_const(t, layout)
        if layout == "nchw" and len(self.shape(t)) != 4:
            raise Unsupported("broadcast of a lower-rank computed tensor against a 4-D one")
        return self.value(t, layout)

    def out_name(self, t, layout):
        return self.pname[t] if layout == "plain" else self.fresh(self.pname[t] + "__nchw")

    def finish(self, t, op_type, inputs, layout, fused=0, **attrs):
        """Emit `op_type` for output tensor t, then its fused activation."""
        final = self.out_name(t, layout)
        if fused == tflite.ActivationFunctionType.NONE:
            self.emit(op_type, inputs, final, **attrs)
        else:
            pre = self.emit(op_type, inputs, self.fresh(self.pname[t] + "__pre"), **attrs)
            self.activation(fused, pre, final)
        (self.nchw if layout == "nchw" else self.plain)[t] = final

    def activation(self, fused, x, out):
        A = tflite.ActivationFunctionType
        if fused == A.RELU:
            return self.emit("Relu", [x], out)
        if fused in (A.RELU6, A.RELU_N1_TO_1):
            lo, hi = (0.0, 6.0) if fused == A.RELU6 else (-1.0, 1.0)
            return self.emit("Clip", [x, self.init(out + "__min", np.array(lo, np.float32)),
                                      self.init(out + "__max", np.array(hi, np.float32))], out)
        if fused == A.TANH:
            return self.emit("Tanh", [x], out)
        raise Unsupported(f"fused activation {fused}")

    # ---- ops ---------------------------------------------------------------------------
    def conv(self, op, ins, outs, depthwise):
        o = options(op, tflite.DepthwiseConv2DOptions if depthwise else tflite.Conv2DOptions)
        x_shape, w = self.shape(ins[0]), self.const(ins[1])  # w: [O, KH, KW, I] (depthwise: [1, KH, KW, C*M])
        cin = x_shape[3]
        if depthwise:
            w_onnx, group = w[0].transpose(2, 0, 1)[:, None], cin
        else:
            w_onnx, group = w.transpose(0, 3, 1, 2), cin // w.shape[3]
        pads = same_pads(x_shape[1:3], w.shape[1:3], (o.StrideH(), o.StrideW()),
                         (o.DilationHFactor(), o.DilationWFactor()), o.Padding(), self.shape(outs[0])[1:3])
        inputs = [self.value(ins[0], "nchw"), self.init(self.pname[ins[1]] + "__oihw", w_onnx)]
        if len(ins) > 2 and ins[2] >= 0:
            inputs.append(self.init(self.pname[ins[2]] + "__b", self.const(ins[2])))
        self.finish(outs[0], "Conv", inputs, "nchw", o.FusedActivationFunction(),
                    kernel_shape=list(w.shape[1:3]), strides=[o.StrideH(), o.StrideW()],
                    dilations=[o.DilationHFactor(), o.DilationWFactor()], pads=pads, group=group)

    def transpose_conv(self, x, w, b, out, padding, stride, fused):
        """TFLite transpose convolution; w is [O, KH, KW, I], padding a tflite.Padding value."""
        in_hw, out_hw = self.shape(x)[1:3], self.shape(out)[1:3]
        begin, end, extra = [], [], []
        for i, k, s, o in zip(in_hw, self.const(w).shape[1:3], stride, out_hw):
            total = (i - 1) * s + k - o  # how much ONNX must crop from the full (VALID) output
            if total < 0:
                begin.append(0), end.append(0), extra.append(-total)
            else:  # SAME crops total // 2 at the start (TFLite's pad_top/pad_left), VALID only at the end
                first = total // 2 if padding == tflite.Padding.SAME else 0
                begin.append(first), end.append(total - first), extra.append(0)
        inputs = [self.value(x, "nchw"), self.init(self.pname[w] + "__iohw", self.const(w).transpose(3, 0, 1, 2))]
        if b is not None and b >= 0:
            inputs.append(self.init(self.pname[b] + "__b", self.const(b)))
        attrs = dict(kernel_shape=list(self.const(w).shape[1:3]), strides=list(stride), pads=begin + end)
        if any(extra):
            attrs["output_padding"] = extra
        self.finish(out, "ConvTranspose", inputs, "nchw", fused, **attrs)

    def pool(self, op, ins, outs, op_type):
        o = options(op, tflite.Pool2DOptions)
        k, s = (o.FilterHeight(), o.FilterWidth()), (o.StrideH(), o.StrideW())
        pads = same_pads(self.shape(ins[0])[1:3], k, s, (1, 1), o.Padding(), self.shape(outs[0])[1:3])
        self.finish(outs[0], op_type, [self.value(ins[0], "nchw")], "nchw", o.FusedActivationFunction(),
                    kernel_shape=list(k), strides=list(s), pads=pads)

    def elementwise(self, ins, outs, op_type, fused=0):
        layout = self.layout_of(ins, outs[0])
        self.finish(outs[0], op_type, [self.operand(t, layout) for t in ins], layout, fused)

    def unary(self, ins, outs, op_type, fused=0, **attrs):
        layout = "nchw" if ins[0] in self.nchw else "plain"
        self.finish(outs[0], op_type, [self.value(ins[0], layout)], layout, fused, **attrs)

    def convert_op(self, i, op):
        code = self.m.OperatorCodes(op.OpcodeIndex())
        c = max(code.BuiltinCode(), code.DeprecatedBuiltinCode())
        name = OP_NAMES.get(c, f"#{c}")
        if c == tflite.BuiltinOperator.CUSTOM:
            name = "CUSTOM:" + code.CustomCode().decode()
        ins = [int(t) for t in op.InputsAsNumpy()] if op.InputsLength() else []
        outs = [int(t) for t in op.OutputsAsNumpy()]
        for t in ins + outs:
            tt = self.g.Tensors(t) if t >= 0 else None
            if tt is not None and tt.Type() != tflite.TensorType.FLOAT32 and not self.is_const(t):
                if not (name == "DEQUANTIZE" and t == outs[0]):
                    raise Unsupported(f"{name}: non-float32 activation {self.pname[t]!r} "
                                      f"({TYPE_NAMES.get(tt.Type())}; quantized models are not supported)")
        handler = OPS.get(name)
        if handler is None:
            raise Unsupported(f"TFLite op {name} (operator #{i}) is not supported")
        handler(self, op, ins, outs)

    def convert(self):
        g = self.g
        graph_inputs, graph_outputs = [], []
        for k in range(g.InputsLength()):
            t = g.Inputs(k)
            if g.Tensors(t).Type() != tflite.TensorType.FLOAT32:
                raise Unsupported(f"input {self.pname[t]!r} is not float32")
            self.plain[t] = self.pname[t]
            graph_inputs.append(helper.make_tensor_value_info(self.pname[t], TensorProto.FLOAT, self.shape(t)))
        for i in range(g.OperatorsLength()):
            self.convert_op(i, g.Operators(i))
        for k in range(g.OutputsLength()):
            t = g.Outputs(k)
            name = self.value(t, "plain")
            graph_outputs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, self.shape(t)))
        graph = helper.make_graph(self.nodes, "converted_from_tflite", graph_inputs, graph_outputs, self.inits)
        model = helper.make_model(graph, producer_name="omokage convert_tflite.py", producer_version="1",
                                  opset_imports=[helper.make_opsetid("", OPSET)])
        model.ir_version = IR_VERSION
        helper.set_model_props(model, {"source_sha256": hashlib.sha256(self.data).hexdigest()})
        return model


def op_dequantize(cv, op, ins, outs):
    if not cv.is_const(ins[0]):
        raise Unsupported("DEQUANTIZE of a computed (non-constant) tensor")
    cv.consts[outs[0]] = cv.const(ins[0])


def op_clip(cv, ins, outs, fused):
    layout = "nchw" if ins[0] in cv.nchw else "plain"
    out = cv.out_name(outs[0], layout)
    cv.activation(fused, cv.value(ins[0], layout), out)
    (cv.nchw if layout == "nchw" else cv.plain)[outs[0]] = out


def op_pad(cv, op, ins, outs):
    pads = cv.const(ins[1]).astype(np.int64)  # [rank, 2], TFLite axis order
    layout = cv.layout_of(ins[:1], outs[0])
    if layout == "nchw":
        pads = pads[list(TO_NCHW)]
    inputs = [cv.value(ins[0], layout), cv.init(cv.pname[ins[1]] + "__onnx", np.concatenate([pads[:, 0], pads[:, 1]]))]
    if len(ins) > 2:  # PADV2: constant value
        inputs.append(cv.init(cv.pname[ins[2]] + "__v", cv.const(ins[2]).reshape(()).astype(np.float32)))
    cv.finish(outs[0], "Pad", inputs, layout)


def op_reshape(cv, op, ins, outs):
    shape = np.array(cv.shape(outs[0]), np.int64)
    cv.finish(outs[0], "Reshape", [cv.value(ins[0], "plain"), cv.init(cv.pname[outs[0]] + "__shape", shape)], "plain")


def op_concat(cv, op, ins, outs):
    o = options(op, tflite.ConcatenationOptions)
    rank = len(cv.shape(outs[0]))
    axis = o.Axis() % rank
    layout = cv.layout_of(ins, outs[0])
    if layout == "nchw":
        axis = TO_NCHW.index(axis)
    cv.finish(outs[0], "Concat", [cv.value(t, layout) for t in ins], layout, o.FusedActivationFunction(), axis=axis)


def op_prelu(cv, op, ins, outs):
    layout = "nchw" if ins[0] in cv.nchw else "plain"
    cv.finish(outs[0], "PRelu", [cv.value(ins[0], layout), cv.broadcast_const(ins[1], layout)], layout)


def op_hard_swish(cv, op, ins, outs):
    # x * relu6(x + 3) / 6 == x * HardSigmoid(x; alpha=1/6, beta=0.5); HardSwish itself is opset 14.
    layout = "nchw" if ins[0] in cv.nchw else "plain"
    x = cv.value(ins[0], layout)
    hs = cv.emit("HardSigmoid", [x], cv.fresh(cv.pname[outs[0]] + "__hsig"), alpha=1.0 / 6.0, beta=0.5)
    cv.finish(outs[0], "Mul", [x, hs], layout)


def op_resize_bilinear(cv, op, ins, outs):
    o = options(op, tflite.ResizeBilinearOptions)
    mode = "align_corners" if o.AlignCorners() else "half_pixel" if o.HalfPixelCenters() else "asymmetric"
    n, h, w, c = cv.shape(outs[0])
    sizes = cv.init(cv.pname[outs[0]] + "__sizes", np.array([n, c, h, w], np.int64))
    cv.finish(outs[0], "Resize", [cv.value(ins[0], "nchw"), "", "", sizes], "nchw",
              mode="linear", coordinate_transformation_mode=mode)


def op_transpose_conv(cv, op, ins, outs):
    o = options(op, tflite.TransposeConvOptions)  # inputs: output_shape, weights, input[, bias]
    fused = o.FusedActivationFunction() if hasattr(o, "FusedActivationFunction") else 0
    cv.transpose_conv(ins[2], ins[1], ins[3] if len(ins) > 3 else None, outs[0], o.Padding(),
                      (o.StrideH(), o.StrideW()), fused)


def op_conv2d_transpose_bias(cv, op, ins, outs):
    # MediaPipe's custom op: inputs input, weights [O, KH, KW, I], bias; options are a raw
    # TfLiteTransposeConvParams struct: int32 padding (1 SAME, 2 VALID), stride_w, stride_h.
    raw = op.CustomOptionsAsNumpy().tobytes()
    padding, sw, sh = np.frombuffer(raw[:12], "<i4")
    if padding not in (1, 2):
        raise Unsupported(f"Convolution2DTransposeBias padding {padding}")
    pad = tflite.Padding.SAME if padding == 1 else tflite.Padding.VALID
    cv.transpose_conv(ins[0], ins[1], ins[2], outs[0], pad, (int(sh), int(sw)), 0)


def op_mean(cv, op, ins, outs):
    o = options(op, tflite.ReducerOptions)
    rank = len(cv.shape(ins[0]))
    axes = sorted(int(a) % rank for a in cv.const(ins[1]).reshape(-1))
    keep = bool(o.KeepDims())
    layout = "nchw" if keep and ins[0] in cv.nchw else "plain"
    if layout == "nchw":
        axes = sorted(TO_NCHW.index(a) for a in axes)
    cv.finish(outs[0], "ReduceMean", [cv.value(ins[0], layout)], layout, axes=axes, keepdims=int(keep))


def _elementwise(op_type, options_cls):
    def handler(cv, op, ins, outs):
        fused = options(op, options_cls).FusedActivationFunction() if op.BuiltinOptions() is not None else 0
        cv.elementwise(ins, outs, op_type, fused)
    return handler


OPS = {
    "CONV_2D": lambda cv, op, ins, outs: cv.conv(op, ins, outs, depthwise=False),
    "DEPTHWISE_CONV_2D": lambda cv, op, ins, outs: cv.conv(op, ins, outs, depthwise=True),
    "MAX_POOL_2D": lambda cv, op, ins, outs: cv.pool(op, ins, outs, "MaxPool"),
    "AVERAGE_POOL_2D": lambda cv, op, ins, outs: cv.pool(op, ins, outs, "AveragePool"),
    "ADD": _elementwise("Add", tflite.AddOptions),
    "SUB": _elementwise("Sub", tflite.SubOptions),
    "MUL": _elementwise("Mul", tflite.MulOptions),
    "DIV": _elementwise("Div", tflite.DivOptions),
    "RELU": lambda cv, op, ins, outs: cv.unary(ins, outs, "Relu"),
    "RELU6": lambda cv, op, ins, outs: op_clip(cv, ins, outs, tflite.ActivationFunctionType.RELU6),
    "RELU_N1_TO_1": lambda cv, op, ins, outs: op_clip(cv, ins, outs, tflite.ActivationFunctionType.RELU_N1_TO_1),
    "LOGISTIC": lambda cv, op, ins, outs: cv.unary(ins, outs, "Sigmoid"),
    "TANH": lambda cv, op, ins, outs: cv.unary(ins, outs, "Tanh"),
    "HARD_SWISH": op_hard_swish,
    "PRELU": op_prelu,
    "DEQUANTIZE": op_dequantize,
    "PAD": op_pad,
    "PADV2": op_pad,
    "RESHAPE": op_reshape,
    "CONCATENATION": op_concat,
    "RESIZE_BILINEAR": op_resize_bilinear,
    "TRANSPOSE_CONV": op_transpose_conv,
    "CUSTOM:Convolution2DTransposeBias": op_conv2d_transpose_bias,
    "MEAN": op_mean,
}


def main(argv):
    if len(argv) != 3:
        print("usage: convert_tflite.py IN.tflite OUT.onnx", file=sys.stderr)
        return 1
    src, dst = argv[1], argv[2]
    try:
        with open(src, "rb") as f:
            data = f.read()
        model = Converter(data).convert()
        onnx.checker.check_model(model)
        blob = model.SerializeToString(deterministic=True)
        tmp = dst + ".part"
        with open(tmp, "wb") as f:
            f.write(blob)
        os.replace(tmp, dst)
    except Unsupported as e:
        print(f"convert_tflite: {src}: unsupported: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - one clear line for the caller, whatever went wrong
        print(f"convert_tflite: {src}: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
