#!/usr/bin/env bash
# Draws docs/architecture.svg from the build's real target graph
# (`cmake --graphviz`, filtered by CMakeGraphVizOptions.cmake), so the picture
# cannot drift from CMakeLists.txt. Needs graphviz (dot, tred).
#   scripts/render-architecture.sh [OUT]   (default docs/architecture.svg; .png works too)
set -euo pipefail
out=$(realpath -m "${1:-$(dirname "$0")/../docs/architecture.svg}")
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake -S . -B "$work/build" -G Ninja -DPOINTMARK_BUILD_TESTS=OFF -DPOINTMARK_BUILD_BENCH=OFF \
  --graphviz="$work/targets.dot" >/dev/null
python3 - "$work/targets.dot" "$work/styled.dot" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
text = re.sub(r"subgraph clusterLegend \{.*?\n\}\n", "", text, flags=re.S)
# Each target with the folder it is built from, coloured by layer.
folder = {
    "pointmark_base": "base/", "pointmark_geometry": "core/geometry/", "pointmark_io": "core/io/",
    "pointmark_spectral": "core/spectral/", "pointmark_extract": "core/extract/",
    "pointmark_identify": "core/identify/",
    "pointmark_attacks": "core/attacks/", "pointmark_core": "core/", "pointmark_evidence": "evidence/", "pointmark_report": "report/",
    "pointmark_storage": "storage/",
    "pointmark_proto": "proto/", "pointmark_server_lib": "server/", "pointmark-server": "server/main.cc",
    "pointmark_client_lib": "client/", "pointmark": "client/main.cc", "pointmark_lab_lib": "lab/",
    "pointmark-lab": "lab/main.cc",
}
colour = {"base/": "#eeeeee", "evidence/": "#f8d8d0", "report/": "#f8d8d0", "core": "#d8e8f8", "storage/": "#f8e8c8", "proto/": "#e8e8e8",
          "server": "#d8f0d8", "client": "#f0d8e8", "lab": "#f0f0c8"}
def style(m):
    name, shape = m.group(2), m.group(3)
    where = folder.get(name, "")
    fill = next((c for k, c in colour.items() if where.startswith(k)), "#ffffff")
    box = "box" if shape == "octagon" else "ellipse"
    return (f'{m.group(1)} [ label = "{name}\\n{where}", shape = {box}, style = "filled,rounded", '
            f'fillcolor = "{fill}" ];')
text = re.sub(r'("node\d+") \[ label = "([^"]+)", shape = (\w+) \];', style, text)
text = text.replace("node [\n", 'rankdir = BT;\nnode [\n  fontname = "Helvetica",\n', 1)
open(sys.argv[2], "w").write(text)
PY
# tred drops edges implied by others (core -> geometry via core -> io), so
# the picture shows the layering; the full edge list is in CMakeLists.txt.
tred "$work/styled.dot" | dot -T"${out##*.}" -o "$out"
echo "render-architecture: wrote $out"
