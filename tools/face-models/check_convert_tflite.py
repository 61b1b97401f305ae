#!/usr/bin/env python3
"""Check crates/data/src/convert_tflite.py against the TFLite reference runtimes.

Usage: python3 check_convert_tflite.py MODULES_DIR ASTRONAUT_PNG OUT_DIR

MODULES_DIR is mediapipe/modules/ of the unpacked mediapipe==0.10.14 wheel; ASTRONAUT_PNG
is skimage/data/astronaut.png from the scikit-image wheel.  Converted models go to OUT_DIR.
Needs (test only): numpy, onnx, onnxruntime, tflite, pillow, ai-edge-litert, and the
mediapipe wheel itself (its InferenceCalculator is the only runtime here that has the
custom op Convolution2DTransposeBias of selfie_segmentation).

References: ai-edge-litert's Interpreter for models with builtin ops only, fed the very
same float32 input as onnxruntime; MediaPipe's own graph (TensorConverterCalculator ->
InferenceCalculator -> TensorsToFloatsCalculator) for every model, fed the same picture
as 8-bit RGB (so random inputs are random 8-bit pictures there).
"""

import os
import subprocess
import sys

import numpy as np
import onnx
import onnxruntime as ort
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
CONVERTER = os.path.join(HERE, "..", "..", "crates", "data", "src", "convert_tflite.py")

# model file, input range (min, max), needs MediaPipe's custom ops
MODELS = {
    "face_detection_short_range": ("face_detection/face_detection_short_range.tflite", (-1.0, 1.0), False),
    "face_landmark": ("face_landmark/face_landmark.tflite", (0.0, 1.0), False),
    "selfie_segmentation": ("selfie_segmentation/selfie_segmentation.tflite", (0.0, 1.0), True),
    "selfie_segmentation_landscape": ("selfie_segmentation/selfie_segmentation_landscape.tflite", (0.0, 1.0), True),
    "iris_landmark": ("iris_landmark/iris_landmark.tflite", (0.0, 1.0), False),
}


def normalise(img_u8, rng):
    lo, hi = rng
    return (img_u8.astype(np.float32) * np.float32((hi - lo) / 255.0) + np.float32(lo))[None]


def run_onnx(path, x):
    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    names = [o.name for o in sess.get_outputs()]
    return dict(zip(names, sess.run(None, {sess.get_inputs()[0].name: x})))


def run_litert(path, x):
    from ai_edge_litert.interpreter import Interpreter
    it = Interpreter(model_path=path, num_threads=1)
    it.allocate_tensors()
    it.set_tensor(it.get_input_details()[0]["index"], x)
    it.invoke()
    return {d["name"]: it.get_tensor(d["index"]).copy() for d in it.get_output_details()}


def run_mediapipe(path, img_u8, rng, n_outputs, delegate):
    """Outputs of `path` run by MediaPipe's InferenceCalculator, as flat float lists."""
    import mediapipe as mp
    ranges = "".join(f"ranges {{ begin: {i} end: {i + 1} }} " for i in range(n_outputs))
    floats = "".join(f'''node {{ calculator: "TensorsToFloatsCalculator" input_stream: "TENSORS:t{i}"
  output_stream: "FLOATS:f{i}" }}\n''' for i in range(n_outputs))
    config = f'''
input_stream: "image"
{"".join(f'output_stream: "f{i}"' + chr(10) for i in range(n_outputs))}
node {{ calculator: "TfLiteCustomOpResolverCalculator" output_side_packet: "OP_RESOLVER:op_resolver" }}
node {{ calculator: "TensorConverterCalculator" input_stream: "IMAGE:image" output_stream: "TENSORS:in"
  options {{ [mediapipe.TensorConverterCalculatorOptions.ext] {{
    output_tensor_float_range {{ min: {rng[0]} max: {rng[1]} }} }} }} }}
node {{ calculator: "InferenceCalculator" input_stream: "TENSORS:in" output_stream: "TENSORS:out"
  input_side_packet: "OP_RESOLVER:op_resolver"
  options {{ [mediapipe.InferenceCalculatorOptions.ext] {{ model_path: "{path}" delegate {{ {delegate} {{}} }} }} }} }}
node {{ calculator: "SplitTensorVectorCalculator" input_stream: "out"
{"".join(f'  output_stream: "t{i}"' + chr(10) for i in range(n_outputs))}
  options {{ [mediapipe.SplitVectorCalculatorOptions.ext] {{ {ranges} }} }} }}
{floats}'''
    graph = mp.CalculatorGraph(graph_config=config)
    got = {}
    for i in range(n_outputs):
        graph.observe_output_stream(f"f{i}", lambda s, p: got.__setitem__(s, np.array(mp.packet_getter.get_float_list(p), np.float32)))
    graph.start_run()
    frame = mp.packet_creator.create_image_frame(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(img_u8))
    graph.add_packet_to_input_stream("image", frame.at(0))
    graph.close()
    return [got[f"f{i}"] for i in range(n_outputs)]


def fit(img, h, w, box=None):
    """Crop `box` (x0, y0, x1, y1) of the picture (default: all) and resize to w x h, bilinear."""
    pil = Image.fromarray(img)
    if box is not None:
        pil = pil.crop(tuple(int(round(v)) for v in box))
    return np.asarray(pil.resize((w, h), Image.BILINEAR))


def anchors_short_range():
    """The 896 anchor centres of face_detection_short_range (w = h = 1)."""
    out = []
    for stride, per_cell in ((8, 2), (16, 6)):
        n = 128 // stride
        for y in range(n):
            for x in range(n):
                out += [((x + 0.5) / n, (y + 0.5) / n)] * per_cell
    return np.array(out, np.float32)


def best_face(reg, cls):
    """Decode the best-scoring detection: box (xc, yc, w, h) and 6 keypoints, in [0,1] of the input."""
    a = anchors_short_range()
    i = int(np.argmax(cls[0, :, 0]))
    r = reg[0, i] / 128.0
    score = 1 / (1 + np.exp(-np.clip(cls[0, i, 0], -100, 100)))
    box = np.array([r[0] + a[i, 0], r[1] + a[i, 1], r[2], r[3]])
    kps = r[4:].reshape(6, 2) + a[i]
    return score, box, kps


def main(modules, astronaut, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    photo = np.asarray(Image.open(astronaut).convert("RGB"))
    ph, pw = photo.shape[:2]
    rng_gen = np.random.default_rng(20240508)
    report = []
    face_box = None
    for name, (rel, rng, custom) in MODELS.items():
        src = os.path.join(modules, rel)
        dst = os.path.join(out_dir, name + ".onnx")
        subprocess.run([sys.executable, CONVERTER, src, dst], check=True)
        again = dst + ".again"
        subprocess.run([sys.executable, CONVERTER, src, again], check=True)
        same = open(dst, "rb").read() == open(again, "rb").read()
        os.remove(again)
        model = onnx.load(dst)
        onnx.checker.check_model(model, full_check=True)
        ops = sorted({n.op_type for n in model.graph.node})
        shp = [d.dim_value for d in model.graph.input[0].type.tensor_type.shape.dim]
        h, w = shp[1], shp[2]
        report.append(f"== {name}: input {model.graph.input[0].name} {shp} range {rng}; deterministic={same}; "
                      f"onnx ops {ops}")
        # inputs: the photo (cropped to the face for the mesh and iris), then random 8-bit pictures
        if name == "face_landmark" and face_box is not None:
            img = fit(photo, h, w, face_box)
        elif name == "iris_landmark" and face_box is not None:
            x0, y0, x1, y1 = face_box  # a box round the subject's right eye (image left), rough
            cx, cy, s = x0 + 0.33 * (x1 - x0), y0 + 0.42 * (y1 - y0), 0.25 * (x1 - x0)
            img = fit(photo, h, w, (cx - s, cy - s, cx + s, cy + s))
        else:
            img = fit(photo, h, w)
        noisy = np.clip(img + rng_gen.normal(0, 12, img.shape), 0, 255).astype(np.uint8)
        cases = [("photo", img), ("noisy", noisy)] + [
            (f"random{k}", rng_gen.integers(0, 256, (h, w, 3), dtype=np.uint8)) for k in range(3)]
        for case, im in cases:
            x = normalise(im, rng)
            got = run_onnx(dst, x)
            names = list(got)
            refs = {}
            if not custom:
                refs["litert"] = run_litert(src, x)
            for delegate in ("tflite", "xnnpack"):
                flat = run_mediapipe(os.path.abspath(src), im, rng, len(names), delegate)
                refs["mediapipe-" + delegate] = {n: f.reshape(got[n].shape) for n, f in zip(names, flat)}
            for ref_name, ref in refs.items():
                diffs = []
                for n in names:
                    d = float(np.max(np.abs(got[n] - ref[n])))
                    diffs.append(f"{n} max|d|={d:.2e} (|ref|max {float(np.max(np.abs(ref[n]))):.3g})")
                line = f"   {case:8s} vs {ref_name:17s}: " + "; ".join(diffs)
                if name == "face_landmark":
                    lm_o = got["conv2d_21"].reshape(468, 3)[:, :2]
                    lm_r = ref["conv2d_21"].reshape(468, 3)[:, :2]
                    e = np.linalg.norm(lm_o - lm_r, axis=1)
                    line += f"; mesh xy error px (192 input): mean {e.mean():.2e} max {e.max():.2e}"
                if name == "selfie_segmentation" or name == "selfie_segmentation_landscape":
                    n = names[0]
                    flips = int(np.sum((got[n] > 0.5) != (ref[n] > 0.5)))
                    line += f"; mask pixels flipped at 0.5: {flips}"
                report.append(line)
            if name == "face_detection_short_range" and case == "photo":
                score, box, kps = best_face(got["regressors"], got["classificators"])
                xc, yc, bw, bh = box * np.array([pw, ph, pw, ph])
                report.append(f"   photo: best face score {score:.3f}, box centre ({xc:.0f},{yc:.0f}) px, "
                              f"size {bw:.0f}x{bh:.0f} px; keypoints px "
                              + " ".join(f"({kx * pw:.0f},{ky * ph:.0f})" for kx, ky in kps))
                s = 1.5 * max(bw, bh) / 2
                face_box = (xc - s, yc - s, xc + s, yc + s)
            if name == "face_landmark" and case == "photo":
                flag = got["conv2d_31"].reshape(())
                report.append(f"   photo: face flag logit {float(flag):.2f} -> presence "
                              f"{1 / (1 + np.exp(-float(flag))):.3f}")
            if name.startswith("selfie") and case == "photo":
                m = got[names[0]][0, :, :, 0]
                report.append(f"   photo: mask mean {m.mean():.3f}, min {m.min():.3f}, max {m.max():.3f}")
                Image.fromarray((m * 255).astype(np.uint8)).save(os.path.join(out_dir, name + "_mask.png"))
    print("\n".join(report))


if __name__ == "__main__":
    main(*sys.argv[1:4])
