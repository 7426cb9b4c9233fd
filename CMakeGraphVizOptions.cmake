# Options for `cmake --graphviz`, which draws docs/architecture.svg
# (scripts/render-architecture.sh): our targets only, no external libraries.
set(GRAPHVIZ_GRAPH_NAME "pointmark targets")
set(GRAPHVIZ_EXTERNAL_LIBS FALSE)
set(GRAPHVIZ_GENERATE_PER_TARGET FALSE)
set(GRAPHVIZ_GENERATE_DEPENDERS FALSE)
set(GRAPHVIZ_IGNORE_TARGETS "_tests$" "bench" "eigen_bench" "embed_timeline" "verify_load")
