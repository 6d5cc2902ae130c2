# vlight_eval: offline quality comparisons (DESIGN.md "eval/"): metrics, query sets, protocols
# (ground truth, leave-one-out), timing, stability cases, the accuracy-against-speed chart and the
# reports.
vlight_add_library(eval
  SOURCES
    src/chart.cpp
    src/evaluate.cpp
    src/metrics.cpp
  PUBLIC_LIBS
    vlight::lightfield
    vlight::capture
    glm::glm
  PRIVATE_LIBS
    opencv_core opencv_imgproc
    TBB::tbb
    nlohmann_json::nlohmann_json
    ${VLIGHT_PLPLOT_TARGET})
