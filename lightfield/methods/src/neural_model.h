// The neural model's parts that the model file needs (reflectance_model.cpp): its JSON.
#pragma once

#include <string>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/reflectance_model.h"

namespace vlight::lightfield {

// vlight:neural: everything but the codes.
std::string neural_json(const NeuralNet& net);
// Parses vlight:neural (codes left empty); errors name the field ("decoder[1].weights: ...").
Expected<NeuralNet> parse_neural_json(const std::string& text);

}  // namespace vlight::lightfield
