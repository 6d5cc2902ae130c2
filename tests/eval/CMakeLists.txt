# eval: metrics and the chart (unit); the protocols on a synthesised package (integration).
vlight_add_test(eval_tests
  SOURCES chart_test.cpp metrics_test.cpp
  LIBS vlight::eval OpenImageIO::OpenImageIO
  LABELS unit)
vlight_add_test(eval_integration_tests
  SOURCES dome_benchmark_test.cpp evaluate_test.cpp
  LIBS vlight::eval
  LABELS integration)
