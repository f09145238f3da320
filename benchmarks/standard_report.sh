#!/usr/bin/env bash
# Issue #13: `mtnav report standard` on 2 CPU cores, then its report, JSON and figures (no GIFs or videos) copied to
# docs/results/standard/. GLOVE is a 300-d GloVe HDF5 keyed by AI2-THOR object types (for MT-ZS).
#   GLOVE=path/to/glove_thorv3_300.hdf5 bash benchmarks/standard_report.sh
set -euo pipefail
out=${OUT:-reports/standard}
mtnav report standard --out "$out" ${GLOVE:+--embeddings "$GLOVE"}
dest=docs/results/standard
mkdir -p "$dest/figures"
cp "$out/report.md" "$out/report.json" "$dest/"
find "$out/figures" -maxdepth 1 -name '*.png' -exec cp {} "$dest/figures/" \;
echo "copied to $dest"
