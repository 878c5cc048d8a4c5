// Training of the paper's neural baselines (dvs/net.hpp) with libtorch.
#pragma once

#include "dvs/net.hpp"

namespace dvs::torchnet {

/// Trains network `o.method` (nn1..nn4) on `d`, as a careful engineer would for 50-100 samples:
/// - joints normalised per joint (mean, standard deviation over the training samples); pixels
///   per output (mean over the observed entries) with one scale per camera (RMS deviation), so
///   that the loss, the mean squared pixel error over the *observed* entries only, weights u
///   and v of every camera in pixels alike;
/// - full-batch Adam from PyTorch's default initialisation (torch::manual_seed(o.seed));
/// - a validation split (o.validation_fraction of the samples, drawn with o.seed) for early
///   stopping (validation mean pixel error every o.eval_every steps, patience o.patience),
///   searched over o.learning_rates x o.weight_decays;
/// - the best configuration retrained on all samples for the number of steps that was best
///   on validation.
/// Deterministic for a seed (single precision, o.threads intra-op threads, restored when the
/// last training ends), also when several threads train at once (seeding and initialisation
/// take a lock: torch's generator is global). Samples without observations are ignored. Throws std::invalid_argument
/// when the options are invalid or fewer than 5 samples have observations.
PixelNet trainNet(const Dataset& d, const NetOptions& o, NetSummary* summary = nullptr);

/// trainNet's type: what the module libdurablevs_torch.so's C entry point
/// `dvs_torch_train_net()` returns (the dvs tool opens the module on first use).
using TrainNet = PixelNet (*)(const Dataset&, const NetOptions&, NetSummary*);

}  // namespace dvs::torchnet
