# vlight-neural-train: the neural method's trainer, the one program that links libtorch (Debian's
# libtorch-dev). Built when libtorch is found, and not in sanitizer or fuzz builds.
add_executable(vlight-neural-train main.cpp)
target_link_libraries(vlight-neural-train PRIVATE
  vlight::lightfield CLI11::CLI11 nlohmann_json::nlohmann_json "${TORCH_LIBRARIES}")
set_target_properties(vlight-neural-train PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
