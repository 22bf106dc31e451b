#!/usr/bin/env bash
# Sourced by the retraining scripts: makes ./real-lib (the real furniture library with its
# fixed split) with the trainer "$T", unless it is there. Real meshes: only the default
# catalog of Debian's sweethome3d and the BlendSwap-CC-0 pack of sweethome3d-furniture
# (every other pack is deleted at once).
if [[ ! -f real-lib/split.json ]]; then
  if [[ ! -d pkgroot ]]; then
    mkdir -p debs && (cd debs && apt-get download sweethome3d sweethome3d-furniture)
    for d in debs/*.deb; do dpkg-deb -x "$d" pkgroot; done
    find pkgroot -name '*.sh3f' ! -name 'BlendSwap-CC-0.sh3f' -delete
    rm -f debs/sweethome3d-furniture_*.deb
  fi
  "$T" import-catalog --source pkgroot --out real-lib
fi
