// Rebuilds models/failure_svm.txt: the linear SVM failure detector of seed §IV-C, trained
// on the registry data with a fixed seed (docs/models.md).
//   train_failure_detector [--data DIR] [--shape-model FILE] [--out FILE]
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "models/failure_training.hpp"
#include "track/failure_detector.hpp"
#include "track/shape_model.hpp"
#include "models/training_data.hpp"

int main(int argc, char** argv) {
  namespace gt = guise::track;
  std::filesystem::path data = gt::default_data_dir();
  std::filesystem::path shape_path = "shape_model.txt";
  std::filesystem::path out = "failure_svm.txt";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--data") && i + 1 < argc) data = argv[++i];
    else if (!std::strcmp(argv[i], "--shape-model") && i + 1 < argc) shape_path = argv[++i];
    else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) out = argv[++i];
    else {
      std::fprintf(stderr, "usage: train_failure_detector [--data DIR] [--shape-model FILE] [--out FILE]\n");
      return 64;
    }
  }
  auto shape = gt::load_shape_model(shape_path);
  if (!shape) { std::fprintf(stderr, "train_failure_detector: %s\n", shape.error().message.c_str()); return 66; }
  auto aligner = gt::Aligner::load();
  if (!aligner) { std::fprintf(stderr, "train_failure_detector: %s\n", aligner.error().message.c_str()); return 66; }
  auto images = gt::failure_training_images(data);
  if (!images) { std::fprintf(stderr, "train_failure_detector: %s\n", images.error().message.c_str()); return 66; }
  gt::DetectorOptions dopt;
  dopt.fallback_full_resolution = true;  // einstein's face is small in its photo
  gt::Detector detector(dopt);
  gt::FailureTrainingReport rep;
  const auto model = gt::train_failure_detector(images.value(),
                                                gt::failure_reference_shape(shape->mean),
                                                *aligner.value(), detector,
                                                gt::kFailureTrainingSeed, &rep);
  const std::string text = gt::serialize_failure_model(model);
  std::ofstream f(out, std::ios::binary);
  f << text;
  if (!f) { std::fprintf(stderr, "train_failure_detector: cannot write %s\n", out.c_str()); return 73; }
  std::printf("wrote %s: %d images (%d without a detected face); train %d pos / %d neg; "
              "held out %d pos / %d neg; threshold %.4f accepts %.1f%% of held-out positives, "
              "rejects %.1f%% of held-out negatives\n",
              out.c_str(), rep.images, rep.images_without_face, rep.train_pos, rep.train_neg,
              rep.held_pos, rep.held_neg, model.threshold, 100.f * rep.held_pos_accept,
              100.f * rep.held_neg_reject);
  std::printf("held-out positives accepted: real %.1f%% of %d, low light %.1f%% of %d, "
              "drawn %.1f%% of %d\n",
              100.f * rep.held_accept_of[0], rep.held_pos_of[0], 100.f * rep.held_accept_of[1],
              rep.held_pos_of[1], 100.f * rep.held_accept_of[2], rep.held_pos_of[2]);
  return 0;
}
