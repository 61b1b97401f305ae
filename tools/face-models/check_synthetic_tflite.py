#!/usr/bin/env python3
"""Check convert_tflite.py on a small TFLite model built here, for the ops and options
that MediaPipe's face models do not use (int8 per-channel weights, RELU6 and RELU_N1_TO_1,
depth multiplier, SAME pools with odd sizes, SUB, DIV, TANH, 4-D CONCATENATION, PADV2,
TRANSPOSE_CONV, align-corners and asymmetric RESIZE_BILINEAR, MEAN, broadcast MUL).

Usage: python3 check_synthetic_tflite.py OUT_DIR
Needs numpy, flatbuffers, tflite, onnx, onnxruntime and ai-edge-litert (the reference).
"""

import importlib
import os
import subprocess
import sys

import flatbuffers
import numpy as np
import onnxruntime as ort
import tflite
from ai_edge_litert.interpreter import Interpreter

HERE = os.path.dirname(os.path.abspath(__file__))
CONVERTER = os.path.join(HERE, "..", "..", "crates", "data", "src", "convert_tflite.py")
T = tflite.TensorType
A = tflite.ActivationFunctionType
P = tflite.Padding


def fb(name):
    return importlib.import_module("tflite." + name)  # the generated module (builder functions)


class ModelBuilder:
    def __init__(self):
        self.tensors, self.buffers, self.ops, self.codes = [], [b""], [], []

    def tensor(self, shape, data=None, dtype=T.FLOAT32, quant=None):
        buf = 0
        if data is not None:
            self.buffers.append(np.ascontiguousarray(data).tobytes())
            buf = len(self.buffers) - 1
        self.tensors.append((list(shape), dtype, buf, f"t{len(self.tensors)}", quant))
        return len(self.tensors) - 1

    def const(self, a, dtype=T.FLOAT32, quant=None):
        return self.tensor(a.shape, a, dtype, quant)

    def op(self, code, ins, outs, options=None):
        """options: (BuiltinOptions name, {field: value}) or None."""
        if code not in self.codes:
            self.codes.append(code)
        self.ops.append((self.codes.index(code), ins, outs, options))

    def build(self, inputs, outputs):
        b = flatbuffers.Builder(1024)

        def ivec(v, dtype=np.int32):
            return b.CreateNumpyVector(np.array(v, dtype))

        def tables(items):
            b.StartVector(4, len(items), 4)
            for off in reversed(items):
                b.PrependUOffsetTRelative(off)
            return b.EndVector()

        bufs = []
        for data in self.buffers:
            d = b.CreateNumpyVector(np.frombuffer(data, np.uint8)) if data else None
            fb("Buffer").Start(b)
            if d is not None:
                fb("Buffer").AddData(b, d)
            bufs.append(fb("Buffer").End(b))
        tens = []
        for shape, dtype, buf, name, quant in self.tensors:
            n, s = b.CreateString(name), ivec(shape)
            q = None
            if quant is not None:
                scale, zp, axis = quant
                sv, zv = b.CreateNumpyVector(np.array(scale, np.float32)), ivec(zp, np.int64)
                m = fb("QuantizationParameters")
                m.Start(b), m.AddScale(b, sv), m.AddZeroPoint(b, zv), m.AddQuantizedDimension(b, axis)
                q = m.End(b)
            m = fb("Tensor")
            m.Start(b), m.AddShape(b, s), m.AddType(b, dtype), m.AddBuffer(b, buf), m.AddName(b, n)
            if q is not None:
                m.AddQuantization(b, q)
            tens.append(m.End(b))
        ops = []
        for code_index, ins, outs, options in self.ops:
            iv, ov = ivec(ins), ivec(outs)
            opt = None
            if options is not None:
                kind, fields = options
                m = fb(kind)
                m.Start(b)
                for k, v in fields.items():
                    getattr(m, "Add" + k)(b, v)
                opt = m.End(b)
            m = fb("Operator")
            m.Start(b), m.AddOpcodeIndex(b, code_index), m.AddInputs(b, iv), m.AddOutputs(b, ov)
            if opt is not None:
                m.AddBuiltinOptionsType(b, getattr(tflite.BuiltinOptions, options[0])), m.AddBuiltinOptions(b, opt)
            ops.append(m.End(b))
        codes = []
        for code in self.codes:
            m = fb("OperatorCode")
            m.Start(b), m.AddDeprecatedBuiltinCode(b, min(code, 127)), m.AddBuiltinCode(b, code), m.AddVersion(b, 1)
            codes.append(m.End(b))
        tv, ov_, iv_, opv = tables(tens), ivec(outputs), ivec(inputs), tables(ops)
        m = fb("SubGraph")
        m.Start(b), m.AddTensors(b, tv), m.AddInputs(b, iv_), m.AddOutputs(b, ov_), m.AddOperators(b, opv)
        sg = m.End(b)
        sgv, cv, bv = tables([sg]), tables(codes), tables(bufs)
        m = fb("Model")
        m.Start(b), m.AddVersion(b, 3), m.AddOperatorCodes(b, cv), m.AddSubgraphs(b, sgv), m.AddBuffers(b, bv)
        b.Finish(m.End(b), file_identifier=b"TFL3")
        return bytes(b.Output())


def synthetic(rng):
    O = tflite.BuiltinOperator
    mb = ModelBuilder()
    f = lambda *s: rng.normal(0, 0.5, s).astype(np.float32)  # noqa: E731
    x = mb.tensor([1, 9, 11, 3])
    # int8 per-channel conv weights through DEQUANTIZE, stride 2 SAME, fused RELU6
    wq = rng.integers(-127, 128, (4, 3, 3, 3)).astype(np.int8)
    scales = rng.uniform(0.002, 0.01, 4).astype(np.float32)
    w8 = mb.const(wq, T.INT8, (scales, [0] * 4, 0))
    w = mb.tensor([4, 3, 3, 3])
    mb.op(O.DEQUANTIZE, [w8], [w])
    c1 = mb.tensor([1, 5, 6, 4])
    mb.op(O.CONV_2D, [x, w, mb.const(f(4))], [c1], ("Conv2DOptions", dict(
        Padding=P.SAME, StrideW=2, StrideH=2, DilationWFactor=1, DilationHFactor=1, FusedActivationFunction=A.RELU6)))
    d = mb.tensor([1, 5, 6, 8])  # depth multiplier 2, fused RELU_N1_TO_1
    mb.op(O.DEPTHWISE_CONV_2D, [c1, mb.const(f(1, 3, 3, 8)), mb.const(f(8))], [d], ("DepthwiseConv2DOptions", dict(
        Padding=P.SAME, StrideW=1, StrideH=1, DepthMultiplier=2, DilationWFactor=1, DilationHFactor=1,
        FusedActivationFunction=A.RELU_N1_TO_1)))
    mp, ap = mb.tensor([1, 3, 3, 8]), mb.tensor([1, 3, 3, 8])
    mb.op(O.MAX_POOL_2D, [d], [mp], ("Pool2DOptions", dict(Padding=P.SAME, StrideW=2, StrideH=2, FilterWidth=3,
                                                          FilterHeight=3)))
    mb.op(O.AVERAGE_POOL_2D, [d], [ap], ("Pool2DOptions", dict(Padding=P.SAME, StrideW=2, StrideH=2, FilterWidth=2,
                                                              FilterHeight=2)))
    sub, div, th = mb.tensor([1, 3, 3, 8]), mb.tensor([1, 3, 3, 8]), mb.tensor([1, 3, 3, 8])
    mb.op(O.SUB, [mp, ap], [sub], ("SubOptions", dict(FusedActivationFunction=A.NONE)))
    mb.op(O.DIV, [sub, mb.const(rng.uniform(0.5, 2, 8).astype(np.float32))], [div],
          ("DivOptions", dict(FusedActivationFunction=A.NONE)))
    mb.op(O.TANH, [div], [th])
    cat = mb.tensor([1, 3, 3, 16])
    mb.op(O.CONCATENATION, [th, mp], [cat], ("ConcatenationOptions", dict(Axis=-1, FusedActivationFunction=A.NONE)))
    pad = mb.tensor([1, 4, 5, 16])
    mb.op(O.PADV2, [cat, mb.const(np.array([[0, 0], [1, 0], [0, 2], [0, 0]], np.int32), T.INT32),
                    mb.const(np.array([0.5], np.float32))], [pad])
    tc = mb.tensor([1, 8, 10, 6])  # 3x3 stride 2 SAME: crop 0 at the start, 1 at the end
    mb.op(O.TRANSPOSE_CONV, [mb.const(np.array([1, 8, 10, 6], np.int32), T.INT32), mb.const(f(6, 3, 3, 16)), pad,
                             mb.const(f(6))], [tc], ("TransposeConvOptions", dict(Padding=P.SAME, StrideW=2, StrideH=2)))
    r1, r2 = mb.tensor([1, 13, 7, 6]), mb.tensor([1, 16, 20, 6])
    mb.op(O.RESIZE_BILINEAR, [tc, mb.const(np.array([13, 7], np.int32), T.INT32)], [r1],
          ("ResizeBilinearOptions", dict(AlignCorners=True, HalfPixelCenters=False)))
    mb.op(O.RESIZE_BILINEAR, [tc, mb.const(np.array([16, 20], np.int32), T.INT32)], [r2],
          ("ResizeBilinearOptions", dict(AlignCorners=False, HalfPixelCenters=False)))
    out_a, out_b, out_c, out_d = mb.tensor([1, 13, 7, 6]), mb.tensor([1, 6]), mb.tensor([1, 16, 20, 1]), \
        mb.tensor([1, 13, 7, 6])
    mb.op(O.RELU6, [r1], [out_a])
    mb.op(O.MEAN, [r2, mb.const(np.array([1, 2], np.int32), T.INT32)], [out_b], ("ReducerOptions", dict(KeepDims=False)))
    mb.op(O.MEAN, [r2, mb.const(np.array([3], np.int32), T.INT32)], [out_c], ("ReducerOptions", dict(KeepDims=True)))
    mb.op(O.MUL, [r1, mb.const(f(1, 1, 1, 6))], [out_d], ("MulOptions", dict(FusedActivationFunction=A.RELU)))
    return mb.build([x], [out_a, out_b, out_c, out_d])


def main(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    rng = np.random.default_rng(7)
    src, dst = os.path.join(out_dir, "synthetic.tflite"), os.path.join(out_dir, "synthetic.onnx")
    with open(src, "wb") as fh:
        fh.write(synthetic(rng))
    subprocess.run([sys.executable, CONVERTER, src, dst], check=True)
    it = Interpreter(model_path=src, num_threads=1)
    it.allocate_tensors()
    sess = ort.InferenceSession(dst, providers=["CPUExecutionProvider"])
    worst = 0.0
    for case in range(3):
        x = rng.uniform(-2, 2, (1, 9, 11, 3)).astype(np.float32)
        it.set_tensor(it.get_input_details()[0]["index"], x)
        it.invoke()
        ref = {d["name"]: it.get_tensor(d["index"]) for d in it.get_output_details()}
        got = dict(zip([o.name for o in sess.get_outputs()], sess.run(None, {sess.get_inputs()[0].name: x})))
        for n in ref:
            diff = float(np.max(np.abs(ref[n] - got[n])))
            worst = max(worst, diff)
            print(f"case {case} {n} {list(ref[n].shape)}: max|d| {diff:.2e} (|ref|max {float(np.abs(ref[n]).max()):.3g})")
    print(f"synthetic: worst max|d| {worst:.2e}")
    return 0 if worst < 1e-4 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
