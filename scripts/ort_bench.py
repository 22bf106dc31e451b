"""onnxruntime's side of scripts/ort_bench.sh: the committed classifier.onnx and epn.onnx
on the inputs `shapecomplete bench-models --write DIR` wrote, one thread, timed the way
bench-models times tract (per pass, per input: the classifier, then the EPN with the
classifier's probabilities of the same scan), or checked against tract's outputs.

    python ort_bench.py --data DIR --models models --runs 10 --warmup 2 --json OUT
    python ort_bench.py --data DIR --models models --check     # max |ort - tract|
"""

import argparse
import json
import os
import sys
import time

import numpy as np
import onnxruntime as ort


def session(path):
    o = ort.SessionOptions()
    o.intra_op_num_threads = 1
    o.inter_op_num_threads = 1
    o.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(path, sess_options=o, providers=["CPUExecutionProvider"])


def load(data):
    desc = json.load(open(os.path.join(data, "inputs.json")))
    n = len(desc["inputs"])

    def read(name, shape):
        a = np.fromfile(os.path.join(data, name + ".f32"), dtype="<f4")
        return a.reshape((n, *shape[1:]))

    return desc, {
        k: read(k, desc[k]) for k in ("input", "probabilities", "embedding", "df_log")
    }


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--models", default="models")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--json")
    p.add_argument("--check", action="store_true")
    a = p.parse_args()
    desc, t = load(a.data)
    cls = session(os.path.join(a.models, "classifier.onnx"))
    epn = session(os.path.join(a.models, "epn.onnx"))
    xs = [t["input"][i : i + 1] for i in range(len(desc["inputs"]))]
    ps = [t["probabilities"][i : i + 1] for i in range(len(desc["inputs"]))]
    epn_inputs = [i.name for i in epn.get_inputs()]
    cls_outputs = [o.name for o in cls.get_outputs()]

    def run_cls(x):
        return cls.run(cls_outputs, {"input": x})

    def run_epn(x, pr):
        feed = {"input": x}
        if "class_probs" in epn_inputs:
            feed["class_probs"] = pr
        return epn.run(["df_log"], feed)[0]

    if a.check:
        diff = {"probabilities": 0.0, "embedding": 0.0, "df_log": 0.0}
        for i, (x, pr) in enumerate(zip(xs, ps)):
            prob, emb = run_cls(x)
            df = run_epn(x, pr)
            for k, v in (("probabilities", prob), ("embedding", emb), ("df_log", df)):
                diff[k] = max(diff[k], float(np.abs(v - t[k][i : i + 1]).max()))
        print(json.dumps({"ort": ort.__version__, "max_abs_diff": diff}))
        return 0 if max(diff.values()) <= 1e-4 else 1

    c_ms, e_ms = [], []
    for k in range(a.warmup + a.runs):
        c, e = [], []
        for x, pr in zip(xs, ps):
            t0 = time.perf_counter()
            run_cls(x)
            t1 = time.perf_counter()
            run_epn(x, pr)
            t2 = time.perf_counter()
            c.append((t1 - t0) * 1e3)
            e.append((t2 - t1) * 1e3)
        if k >= a.warmup:
            c_ms += c
            e_ms += e
    report = {
        "runtime": "onnxruntime " + ort.__version__,
        "inputs": desc["inputs"],
        "runs": a.runs,
        "classifier": {"calls_ms": c_ms, "median_ms": float(np.median(c_ms))},
        "epn": {"calls_ms": e_ms, "median_ms": float(np.median(e_ms))},
    }
    if a.json:
        json.dump(report, open(a.json, "w"))
    print(
        "onnxruntime %s, one thread: classifier %.3f ms, epn %.3f ms (medians)"
        % (ort.__version__, report["classifier"]["median_ms"], report["epn"]["median_ms"])
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
