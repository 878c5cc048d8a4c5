// Learn a model from a dataset file and judge it on held-out samples.
//
//   learn_and_evaluate TRAIN.jsonl TEST.jsonl [MODEL_OUT.json]
//
// A dataset is joint angles + pixel detections (durablevs-dataset/1); `dvs synth` or
// `dvs collect` write one, and so can your robot. No calibration is needed.
#include <cstdio>
#include <exception>

#include <dvs/evaluate.hpp>
#include <dvs/formats.hpp>
#include <dvs/learn.hpp>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s TRAIN.jsonl TEST.jsonl [MODEL_OUT.json]\n", argv[0]);
    return 2;
  }
  try {
    const dvs::Dataset train = dvs::readDataset(argv[1]);
    const dvs::Dataset test = dvs::readDataset(argv[2]);

    // Stages A (cameras + structure + free poses), B (kinematics), C (everything).
    dvs::LearnOptions options;
    options.method = dvs::LearnMethod::Dvs;
    dvs::LearnSummary summary;
    const dvs::Model model = dvs::learn(train, options, &summary);
    for (const dvs::StageSummary& s : summary.stages) std::printf("%s\n", s.brief().c_str());
    std::printf("%zu of %zu training observations set aside as outliers\n", summary.rejected, summary.observations);
    // What the training data can tell about new samples (the noise floor is 1).
    std::printf("forecast on new samples: %.3fx the noise floor (%.3f px)\n", summary.expected_ratio,
                summary.forecastMeanPx());
    if (summary.samples_for_105 > static_cast<int>(train.samples.size()))
      std::printf("  about %d samples would give 1.05x\n", summary.samples_for_105);

    // The paper's metric: mean pixel distance between predicted and detected features.
    const dvs::Evaluation e = dvs::evaluate(model, test);
    std::printf("held-out error: mean %.3f px, median %.3f px over %zu observations\n", e.overall.mean,
                e.overall.median, e.overall.count);
    for (std::size_t c = 0; c < e.per_camera.size(); ++c)
      std::printf("  camera %-8s mean %.3f px\n", model.cameras[c].name.c_str(), e.per_camera[c].mean);

    if (argc > 3) dvs::writeModel(argv[3], model);
    return 0;
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "error: %s\n", ex.what());
    return 1;
  }
}
