#!/usr/bin/env python3
"""The trainer's networks in PyTorch, for the side-by-side speed table (issue 26).

The same 3D-EPN (`epn-unet-class`: U-Net skips, the class vector at fc1, smooth-L1 on
all voxels) and classifier as src/train/models.rs, layer for layer: the same kernels,
strides, paddings, channels, batch norms (eps 1e-5, training mode), activations (leaky
ReLU 0.2 in the encoder, ReLU in the decoder), skip order (decoder features first) and
Adam (lr 1e-3, betas 0.9/0.999, eps 1e-8, no weight decay); the parameter count is
checked against `shapecomplete-train bench-train` by scripts/train_speed.sh.

Runs WARMUP steps, then STEPS timed steps of forward + backward + optimizer step on
random inputs of the real shapes ([B,2,32,32,32] + [B,8] class probabilities ->
[B,1,32,32,32]) and prints / writes (--json) the median samples/s and the median of each
phase, in the JSON layout of `bench-train`.

    python3 scripts/train_speed.py --network epn --width 16 --batch 16 --threads 2 --steps 10
"""

import argparse
import json
import statistics
import sys
import time
import warnings

warnings.filterwarnings("ignore", message="Failed to initialize NumPy")  # numpy is not needed
import torch  # noqa: E402
from torch import nn  # noqa: E402
import torch.nn.functional as F  # noqa: E402

N_CLASSES = 8
DIM = 32
LEAKY = 0.2
BN_EPS = 1e-5


def block(conv, bn_channels, act):
    layers = [conv]
    if bn_channels:
        layers.append(nn.BatchNorm3d(bn_channels, eps=BN_EPS))
    if act == "leaky":
        layers.append(nn.LeakyReLU(LEAKY))
    elif act == "relu":
        layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def down(cin, cout, bn, act, stride=2, pad=1):
    return block(nn.Conv3d(cin, cout, 4, stride, pad), cout if bn else 0, act)


def up(cin, cout, bn, act, stride=2, pad=1):
    return block(nn.ConvTranspose3d(cin, cout, 4, stride, pad), cout if bn else 0, act)


class Epn(nn.Module):
    """3D-EPN-unet-class of src/train/models.rs (`Epn`, variant UnetClass)."""

    def __init__(self, w, n_classes=N_CLASSES):
        super().__init__()
        self.enc1 = down(2, w, False, "leaky")
        self.enc2 = down(w, 2 * w, True, "leaky")
        self.enc3 = down(2 * w, 4 * w, True, "leaky")
        self.enc4 = down(4 * w, 8 * w, True, "leaky", stride=1, pad=0)
        self.fc1 = nn.Linear(8 * w + n_classes, 8 * w)
        self.fc2 = nn.Linear(8 * w, 8 * w)
        self.dec1 = up(2 * 8 * w, 4 * w, True, "relu", stride=1, pad=0)
        self.dec2 = up(2 * 4 * w, 2 * w, True, "relu")
        self.dec3 = up(2 * 2 * w, w, True, "relu")
        self.dec4 = up(2 * w, 1, False, None)

    def forward(self, x, probs):
        e1 = self.enc1(x)
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        e4 = self.enc4(e3)
        n, c = e4.shape[:2]
        z = torch.cat([e4.reshape(n, c), probs], 1)
        z = F.relu(self.fc1(z))
        z = F.relu(self.fc2(z))
        d = z.reshape(n, c, 1, 1, 1)
        d = self.dec1(torch.cat([d, e4], 1))
        d = self.dec2(torch.cat([d, e3], 1))
        d = self.dec3(torch.cat([d, e2], 1))
        return self.dec4(torch.cat([d, e1], 1))


class Classifier(nn.Module):
    """The 3D classifier of src/train/models.rs (`Classifier`)."""

    def __init__(self, w, embedding=128, n_classes=N_CLASSES):
        super().__init__()
        self.convs = nn.Sequential(
            down(2, w, True, "relu"),
            down(w, 2 * w, True, "relu"),
            down(2 * w, 4 * w, True, "relu"),
            down(4 * w, 8 * w, True, "relu", stride=1, pad=0),
        )
        self.embed = nn.Linear(8 * w, embedding)
        self.head = nn.Linear(embedding, n_classes)

    def forward(self, x):
        x = self.convs(x).flatten(1)
        return self.head(F.relu(self.embed(x)))


def random_batch(b, gen):
    """Inputs like the trainer's: min(|sdf|, 3) and a ±1 known flag; targets ln(df + 1)
    of a df in [0, 3]; class probabilities that sum to 1; class labels."""
    dist = torch.rand(b, 1, DIM, DIM, DIM, generator=gen) * 3.0
    known = torch.where(torch.rand(b, 1, DIM, DIM, DIM, generator=gen) < 0.5, 1.0, -1.0)
    x = torch.cat([dist, known], 1)
    target = torch.log1p(torch.rand(b, 1, DIM, DIM, DIM, generator=gen) * 3.0)
    probs = torch.softmax(torch.randn(b, N_CLASSES, generator=gen), 1)
    labels = torch.randint(0, N_CLASSES, (b,), generator=gen)
    return x, target, probs, labels


def median_ms(values):
    return statistics.median(values) * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--network", choices=["epn", "classifier"], default="epn")
    ap.add_argument("--width", type=int, default=16)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", help="write the result here")
    a = ap.parse_args()
    if a.width < 1 or a.batch < 2 or a.steps < 1 or a.warmup < 0 or a.threads < 1:
        sys.exit("--width >= 1, --batch >= 2 (batch norm), --steps >= 1, --warmup >= 0, --threads >= 1")

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    gen = torch.Generator().manual_seed(a.seed)
    model = Epn(a.width) if a.network == "epn" else Classifier(a.width)
    model.train()
    optim = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.9, 0.999), eps=1e-8)
    # Two batches, alternated: fresh data without timing its generation.
    batches = [random_batch(a.batch, gen) for _ in range(2)]

    steps = []
    for i in range(a.warmup + a.steps):
        x, target, probs, labels = batches[i % 2]
        t0 = time.perf_counter()
        if a.network == "epn":
            loss = F.smooth_l1_loss(model(x, probs), target, beta=1.0)
        else:
            loss = F.cross_entropy(model(x), labels)
        value = loss.item()  # the trainer reads the loss before its backward pass
        t1 = time.perf_counter()
        optim.zero_grad(set_to_none=True)
        loss.backward()
        t2 = time.perf_counter()
        optim.step()
        t3 = time.perf_counter()
        if not torch.isfinite(torch.tensor(value)):
            sys.exit(f"the loss became {value}")
        if i >= a.warmup:
            steps.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0))

    totals = [s[3] for s in steps]
    out = {
        "framework": f"torch {torch.__version__}",
        "network": a.network,
        "variant": "epn-unet-class" if a.network == "epn" else None,
        "loss": "smooth-l1" if a.network == "epn" else "cross-entropy",
        "width": a.width,
        "batch": a.batch,
        "warmup": a.warmup,
        "steps": a.steps,
        "threads": torch.get_num_threads(),
        "parameters": sum(p.numel() for p in model.parameters()),
        "median_samples_per_second": statistics.median(a.batch / t for t in totals),
        "median_step_ms": median_ms(totals),
        "median_forward_ms": median_ms([s[0] for s in steps]),
        "median_backward_ms": median_ms([s[1] for s in steps]),
        "median_optimizer_ms": median_ms([s[2] for s in steps]),
        "steps_ms": [
            {"forward": f * 1e3, "backward": b * 1e3, "optimizer": o * 1e3, "total": t * 1e3}
            for f, b, o, t in steps
        ],
    }
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    print(
        f"{out['framework']} {a.network} width {a.width} batch {a.batch}, {out['threads']} threads, "
        f"{out['parameters']} parameters: {out['median_samples_per_second']:.1f} samples/s "
        f"(step {out['median_step_ms']:.0f} ms: forward {out['median_forward_ms']:.0f}, "
        f"backward {out['median_backward_ms']:.0f}, optimizer {out['median_optimizer_ms']:.0f})"
    )


if __name__ == "__main__":
    main()
