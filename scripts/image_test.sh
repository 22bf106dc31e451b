#!/usr/bin/env bash
# Builds the repository's Dockerfile for real and runs the image: the end-to-end test of
# the container (deploy/README.md, "The image, built and run").
#
#   sudo scripts/image_test.sh                          # bases if missing, build, run, stop
#   CARGO_PROFILE=release sudo scripts/image_test.sh    # the faster non-LTO build
#   REBUILD_BASES=1 NO_CACHE=1 sudo scripts/image_test.sh   # everything from scratch
#
# No image registry is needed (none is reachable on the build machines):
#   1. bases, made locally with mmdebstrap from Debian bookworm (the release of both
#      upstream bases) and imported with `podman import`:
#        - RUNTIME_IMAGE stand-in for debian:bookworm-slim: `--variant=minbase`, the same
#          apt sources (bookworm, bookworm-updates, bookworm-security) and the same
#          dpkg path excludes (docs, man pages, locales) as the Docker official image;
#        - RUST_IMAGE stand-in for rust:1.95-slim-bookworm: minbase plus gcc, libc6-dev
#          and ca-certificates (what rust:*-slim adds) and this machine's Rust toolchain
#          (the sysroot of `rustc`, RUST_SYSROOT, checked to be RUST_VERSION) copied to
#          /usr/local/rust, CARGO_HOME=/usr/local/cargo, PATH as in the rust image, and
#          the extra CAs this machine trusts (EXTRA_CA_DIR: the sandboxes reach crates.io
#          through a TLS-intercepting egress proxy);
#      kept between runs (REBUILD_BASES=1 makes them again);
#   2. `buildah build` of ./Dockerfile unchanged, the bases passed through its
#      RUST_IMAGE / RUNTIME_IMAGE build args (and CARGO_PROFILE when set), Docker
#      format so that HEALTHCHECK and STOPSIGNAL are kept; the builder downloads crates
#      from crates.io and the sweethome3d packages from Debian, as a real build does;
#   3. `podman run` of the image (its own ENTRYPOINT / CMD / USER / ENV), the port
#      published on 127.0.0.1; the image's HEALTHCHECK command is run with
#      `podman healthcheck run` every POLL seconds until it reports healthy (podman
#      schedules health checks with systemd timers; without systemd nothing runs them);
#   4. a completion: the image's own bundled sample (GET /v1/samples/chair.sdf) posted to
#      POST /v1/complete (128³ PLY and JSON), checked for 200, a PLY with faces and the
#      class;
#   5. the drain: two completions in flight, then `podman stop` (the image's STOPSIGNAL,
#      SIGTERM; 40 s before SIGKILL); both must answer 200, the container must exit 0
#      and log the drain (`shutting down` with SIGTERM, then `stopped` drained=true);
#   6. the times of every phase and every Dockerfile step, and the image size.
#
# Needs root (rootful podman: the sandboxes here have no subuid ranges), buildah,
# podman, runc, mmdebstrap, curl, python3 (Debian: apt-get install buildah podman runc
# mmdebstrap uidmap curl python3). Output under WORK (default /var/tmp/shapecomplete-image):
# build.log (timestamped), server.log, the answers. The container is removed at the end;
# the images are kept (CLEAN=1 removes the built one).
#
# Sandbox settings (defaults fit any host; see deploy/README.md for why):
#   OCI_RUNTIME=runc  crun 1.8 (bookworm) refuses cgroup v1/v2 hybrid hosts;
#   ULIMITS           nofile and nproc at this shell's hard limits (nproc at most 32768,
#                     podman lowers its own to that): podman's defaults (1048576) need
#                     CAP_SYS_RESOURCE to raise, which containers often lack.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD

WORK=${WORK:-/var/tmp/shapecomplete-image}
SUITE=bookworm
MIRROR=${MIRROR:-http://deb.debian.org/debian}
SECURITY_MIRROR=${SECURITY_MIRROR:-http://deb.debian.org/debian-security}
RUST_VERSION=${RUST_VERSION:-1.95}
RUST_SYSROOT=${RUST_SYSROOT:-$(rustc --print sysroot 2>/dev/null || true)}
EXTRA_CA_DIR=${EXTRA_CA_DIR:-/usr/local/share/ca-certificates}
BASE_RUNTIME=${BASE_RUNTIME:-localhost/local/debian:bookworm-slim}
BASE_RUST=${BASE_RUST:-localhost/local/rust:${RUST_VERSION}-slim-bookworm}
IMAGE=${IMAGE:-localhost/shapecomplete:image-test}
CONTAINER=${CONTAINER:-shapecomplete-image-test}
CARGO_PROFILE=${CARGO_PROFILE:-}
NICE=${NICE:-15}
POLL=${POLL:-1}
HEALTH_TIMEOUT=${HEALTH_TIMEOUT:-120}
OCI_RUNTIME=${OCI_RUNTIME:-runc}
nproc_hard=$(ulimit -Hu)
[[ $nproc_hard == unlimited || $nproc_hard -gt 32768 ]] && nproc_hard=32768
ULIMITS=${ULIMITS:-"nofile=$(ulimit -Hn):$(ulimit -Hn) nproc=$nproc_hard:$nproc_hard"}

for tool in buildah podman mmdebstrap curl python3 "$OCI_RUNTIME"; do
  command -v "$tool" >/dev/null || {
    echo "needs $tool (apt-get install buildah podman runc mmdebstrap uidmap curl python3)" >&2
    exit 1
  }
done
[[ $(id -u) == 0 ]] || { echo "run as root (rootful podman and mmdebstrap)" >&2; exit 1; }
mkdir -p "$WORK"

ulimit_flags=()
for u in $ULIMITS; do ulimit_flags+=(--ulimit "$u"); done
run_flags=(--runtime "$OCI_RUNTIME" "${ulimit_flags[@]}")

cleanup() {
  podman rm -f -t 0 "$CONTAINER" >/dev/null 2>&1 || true
  if [[ ${CLEAN:-0} == 1 ]]; then podman rmi -f "$IMAGE" >/dev/null 2>&1 || true; fi
}
trap cleanup EXIT

# Prints each line of stdin with the seconds since $1 (epoch seconds).
stamp() {
  local t0=$1 line now
  while IFS= read -r line; do
    printf -v now '%(%s)T' -1
    printf '[%5ds] %s\n' $((now - t0)) "$line"
  done
}
now() { date +%s.%N; }
secs() { python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.2f}')" "$1" "$2"; }
declare -a REPORT=()
report() { REPORT+=("$1"); echo "== $1"; }

# ---------------------------------------------------------------------------------------
# 1. Bases.
sources=("deb $MIRROR $SUITE main" "deb $MIRROR $SUITE-updates main"
  "deb $SECURITY_MIRROR $SUITE-security main")
# The path excludes of the Docker official debian images (/etc/dpkg/dpkg.cfg.d/docker).
dpkg_opts=()
for p in '/usr/share/doc/*' '/usr/share/man/*' '/usr/share/groff/*' '/usr/share/info/*' \
  '/usr/share/lintian/*' '/usr/share/linda/*' '/usr/share/locale/*'; do
  dpkg_opts+=(--dpkgopt="path-exclude=$p")
done
dpkg_opts+=(--dpkgopt='path-include=/usr/share/doc/*/copyright')
# /usr merged by mmdebstrap's hook, as debuerreotype does for the official images,
# instead of the usrmerge package (which pulls in perl: 50 MB more).
dpkg_opts+=(--hook-dir=/usr/share/mmdebstrap/hooks/merged-usr)

have_image() { podman image exists "$1"; }

if [[ ${REBUILD_BASES:-0} == 1 ]] || ! have_image "$BASE_RUNTIME"; then
  t=$(now)
  rm -f "$WORK/runtime-base.tar"
  nice -n "$NICE" mmdebstrap --quiet --variant=minbase "${dpkg_opts[@]}" \
    "$SUITE" "$WORK/runtime-base.tar" "${sources[@]}"
  podman import --quiet --change 'CMD ["bash"]' "$WORK/runtime-base.tar" "$BASE_RUNTIME" >/dev/null
  rm -f "$WORK/runtime-base.tar"
  report "runtime base $BASE_RUNTIME made (mmdebstrap minbase + import): $(secs "$t" "$(now)") s"
else
  report "runtime base $BASE_RUNTIME: kept from an earlier run"
fi

if [[ ${REBUILD_BASES:-0} == 1 ]] || ! have_image "$BASE_RUST"; then
  [[ -x $RUST_SYSROOT/bin/cargo && -x $RUST_SYSROOT/bin/rustc ]] || {
    echo "no Rust toolchain at RUST_SYSROOT=$RUST_SYSROOT (set it to a $RUST_VERSION sysroot)" >&2
    exit 1
  }
  have=$("$RUST_SYSROOT/bin/rustc" --version)
  [[ $have == "rustc $RUST_VERSION".* ]] || {
    echo "RUST_SYSROOT has $have, the Dockerfile's builder is Rust $RUST_VERSION" >&2
    exit 1
  }
  t=$(now)
  rm -f "$WORK/rust-base.tar"
  # The toolchain's bin/ and lib/ only (not its 800 MB of docs), as rust:*-slim has no
  # docs either; cargo and rustc at /usr/local/rust/bin, CARGO_HOME empty.
  # The CAs this machine trusts beyond Debian's (EXTRA_CA_DIR, *.crt: e.g. an egress
  # proxy's) are trusted in the builder too, which downloads crates over HTTPS.
  ca_hooks=()
  for crt in "$EXTRA_CA_DIR"/*.crt; do
    [[ -f $crt ]] && ca_hooks+=(--customize-hook="copy-in $crt /usr/local/share/ca-certificates")
  done
  ((${#ca_hooks[@]})) && ca_hooks+=(--customize-hook='chroot "$1" update-ca-certificates >/dev/null 2>&1')
  nice -n "$NICE" mmdebstrap --quiet --variant=minbase "${dpkg_opts[@]}" \
    --include=ca-certificates,gcc,libc6-dev \
    --customize-hook='mkdir -p "$1/usr/local/rust" "$1/usr/local/cargo"' \
    --customize-hook="copy-in $RUST_SYSROOT/bin $RUST_SYSROOT/lib /usr/local/rust" \
    "${ca_hooks[@]}" \
    "$SUITE" "$WORK/rust-base.tar" "${sources[@]}"
  podman import --quiet \
    --change 'ENV CARGO_HOME=/usr/local/cargo' \
    --change 'ENV PATH=/usr/local/cargo/bin:/usr/local/rust/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["bash"]' \
    "$WORK/rust-base.tar" "$BASE_RUST" >/dev/null
  rm -f "$WORK/rust-base.tar"
  report "builder base $BASE_RUST made (mmdebstrap + $have): $(secs "$t" "$(now)") s"
else
  report "builder base $BASE_RUST: kept from an earlier run"
fi
report "builder base says: $(podman run --rm "${run_flags[@]}" "$BASE_RUST" sh -c 'rustc --version; cargo --version' | tr '\n' ' ')"

# ---------------------------------------------------------------------------------------
# 2. The image, from ./Dockerfile unchanged.
build_args=(--build-arg "RUST_IMAGE=$BASE_RUST" --build-arg "RUNTIME_IMAGE=$BASE_RUNTIME")
[[ -n $CARGO_PROFILE ]] && build_args+=(--build-arg "CARGO_PROFILE=$CARGO_PROFILE")
cache=(--layers)
[[ ${NO_CACHE:-0} == 1 ]] && cache+=(--no-cache)
echo "== building $IMAGE (log: $WORK/build.log)"
t=$(now)
t0=$(date +%s)
set +e
nice -n "$NICE" buildah build --format docker "${cache[@]}" --pull=never \
  "${run_flags[@]}" "${build_args[@]}" \
  -f Dockerfile -t "$IMAGE" "$REPO" 2>&1 | stamp "$t0" > "$WORK/build.log"
rc=${PIPESTATUS[0]}
set -e
if [[ $rc != 0 ]]; then
  tail -n 40 "$WORK/build.log" >&2
  echo "buildah build failed (exit $rc); the whole log is $WORK/build.log" >&2
  exit 1
fi
report "image built: $(secs "$t" "$(now)") s${CARGO_PROFILE:+ (CARGO_PROFILE=$CARGO_PROFILE)}"
# Time of each Dockerfile step (from the timestamps of its STEP line and the next one).
python3 - "$WORK/build.log" <<'EOF'
import re, sys
steps = []
last = 0
for line in open(sys.argv[1], encoding="utf-8", errors="replace"):
    m = re.match(r"\[\s*(\d+)s\] (.*)", line)
    if not m:
        continue
    t, text = int(m.group(1)), m.group(2)
    last = t
    if text.startswith("STEP "):
        steps.append([t, text])
for i, (t, text) in enumerate(steps):
    end = steps[i + 1][0] if i + 1 < len(steps) else last
    if end - t >= 2:
        print(f"   {end - t:5d} s  {text[:110]}")
EOF
size=$(podman image inspect --format '{{.Size}}' "$IMAGE")
report "image size: $((size / 1000000)) MB"
report "image config: user $(podman image inspect --format '{{.Config.User}}' "$IMAGE"), stop signal $(podman image inspect --format '{{.Config.StopSignal}}' "$IMAGE"), healthcheck $(podman image inspect --format '{{json .HealthCheck.Test}}' "$IMAGE")"

# ---------------------------------------------------------------------------------------
# 3. Run it and wait for the HEALTHCHECK.
PORT=${PORT:-$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}
URL=http://127.0.0.1:$PORT
podman rm -f -t 0 "$CONTAINER" >/dev/null 2>&1 || true
t=$(now)
# podman logs an error about systemd (its health-check timers) on hosts without it; the
# loop below runs the health check instead.
podman run -d --name "$CONTAINER" "${run_flags[@]}" -p "127.0.0.1:$PORT:8080" "$IMAGE" \
  > "$WORK/run.out" 2> "$WORK/run.err" || { cat "$WORK/run.err" >&2; exit 1; }
status=
while true; do
  if podman healthcheck run "$CONTAINER" > /dev/null 2>&1; then
    status=$(podman inspect --format '{{.State.Health.Status}}' "$CONTAINER")
    [[ $status == healthy ]] && break
  fi
  running=$(podman inspect --format '{{.State.Running}}' "$CONTAINER")
  if [[ $running != true ]]; then
    podman logs "$CONTAINER" >&2 || true
    echo "the container stopped before it was healthy" >&2
    exit 1
  fi
  if (($(date +%s) - ${t%.*} > HEALTH_TIMEOUT)); then
    podman logs "$CONTAINER" >&2 || true
    echo "not healthy after $HEALTH_TIMEOUT s (status: $status)" >&2
    exit 1
  fi
  sleep "$POLL"
done
report "container healthy (HEALTHCHECK polled every ${POLL} s): $(secs "$t" "$(now)") s after podman run"

# ---------------------------------------------------------------------------------------
# 4. A completion of the image's bundled sample.
curl -fsS "$URL/v1/samples" -o "$WORK/samples.json"
sample_url=$(python3 -c 'import json, sys; print(next(s["url"] for s in json.load(open(sys.argv[1])) if s["name"] == "chair"))' "$WORK/samples.json")
curl -fsS "$URL$sample_url" -o "$WORK/chair.sdf"
t=$(now)
code=$(curl -sS --data-binary @"$WORK/chair.sdf" -H 'Content-Type: application/octet-stream' \
  -o "$WORK/chair.ply" -w '%{http_code}' "$URL/v1/complete?format=ply&resolution=128")
dt=$(secs "$t" "$(now)")
[[ $code == 200 ]] || { echo "POST /v1/complete: HTTP $code" >&2; head -c 600 "$WORK/chair.ply" >&2; exit 1; }
faces=$(python3 - "$WORK/chair.ply" <<'EOF'
import sys
head = open(sys.argv[1], "rb").read(4096)
assert head.startswith(b"ply\n"), head[:40]
faces = [l for l in head.split(b"end_header")[0].split(b"\n") if l.startswith(b"element face")]
n = int(faces[0].split()[2])
assert n > 1000, n
print(n)
EOF
)
report "completion of the bundled chair sample (128³ PLY): HTTP 200, $faces triangles, $(stat -c %s "$WORK/chair.ply") bytes, $dt s"
curl -fsS --data-binary @"$WORK/chair.sdf" -H 'Content-Type: application/octet-stream' \
  -H 'Accept: application/json' "$URL/v1/complete" -o "$WORK/chair.json"
report "JSON answer: $(python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); print("class", r["class"], "timings_ms", r["timings_ms"])' "$WORK/chair.json")"

# ---------------------------------------------------------------------------------------
# 5. SIGTERM with completions in flight: they finish, the container exits 0.
for i in 1 2; do
  (curl -sS --data-binary @"$WORK/chair.sdf" -H 'Content-Type: application/octet-stream' \
    -o "$WORK/drain$i.ply" -w '%{http_code}' "$URL/v1/complete?format=ply&resolution=128" \
    > "$WORK/drain$i.code" 2> "$WORK/drain$i.err" || true) &
done
# Until the server counts them as running (shapecomplete_in_flight, GET /metrics).
in_flight=0
for _ in $(seq 200); do
  in_flight=$(curl -fsS "$URL/metrics" | awk '$1 == "shapecomplete_in_flight" {print $2}')
  [[ ${in_flight%.*} -ge 1 ]] && break
  sleep 0.01
done
t=$(now)
podman stop --time 40 "$CONTAINER" > /dev/null
drain=$(secs "$t" "$(now)")
wait
exit_code=$(podman inspect --format '{{.State.ExitCode}}' "$CONTAINER")
podman logs "$CONTAINER" > "$WORK/server.log" 2>&1
codes="$(cat "$WORK/drain1.code") $(cat "$WORK/drain2.code")"
grep -q '"shutting down: draining in-flight requests"' "$WORK/server.log" \
  && grep -q 'SIGTERM' "$WORK/server.log" \
  || { tail -n 20 "$WORK/server.log" >&2; echo "no SIGTERM drain in the log" >&2; exit 1; }
stopped=$(grep '"stopped"' "$WORK/server.log" | tail -n 1)
[[ $stopped == *'"drained":true'* ]] || { echo "log: $stopped" >&2; echo "not drained" >&2; exit 1; }
[[ $codes == "200 200" ]] || { cat "$WORK"/drain*.err >&2; echo "in-flight answers: $codes" >&2; exit 1; }
[[ $exit_code == 0 ]] || { tail -n 20 "$WORK/server.log" >&2; echo "exit code $exit_code" >&2; exit 1; }
report "podman stop (SIGTERM) with $in_flight completion(s) in flight: answers $codes, exit code 0, $drain s; server: $(python3 -c 'import json, sys; f = json.loads(sys.argv[1]).get("fields", json.loads(sys.argv[1])); print({k: f[k] for k in ("drained", "secs") if k in f})' "$stopped")"

echo
echo "image_test: passed"
printf '  %s\n' "${REPORT[@]}"
