// The torch plugin as a module the dvs tool opens when it first trains a network: its one
// entry point hands out dvs::torchnet::trainNet.
#include "dvs_torch/torch_net.hpp"

extern "C" __attribute__((visibility("default"))) dvs::torchnet::TrainNet dvs_torch_train_net() {
  return &dvs::torchnet::trainNet;
}
