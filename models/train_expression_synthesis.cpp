// Trains the expression synthesis M_e of eq. 8 (kernel ridge regression, Gaussian kernel,
// width and ridge by leave-one-out) from a folder of subjects x {neutral, anger, disgust,
// fear, joy, sadness, surprise}.pts and writes the text model transfer::KrrSynthesis reads.
//   train_expression_synthesis DB_DIR OUT.txt
#include <cstdio>
#include <fstream>

#include "transfer/synthesis.hpp"

int main(int argc, char** argv) {
  using namespace guise;
  if (argc != 3) {
    std::fprintf(stderr,
                 "usage: %s DB_DIR OUT.txt\n  DB_DIR holds one folder per subject with "
                 "neutral.pts, anger.pts, disgust.pts, fear.pts, joy.pts, sadness.pts and "
                 "surprise.pts (iBUG 68-point .pts files of frontal images)\n", argv[0]);
    return 2;
  }
  auto subjects = transfer::read_expression_database(argv[1]);
  if (!subjects) {
    std::fprintf(stderr, "error: %s\n", subjects.error().message.c_str());
    return exit_code_for(subjects.error().code);
  }
  auto model = transfer::KrrSynthesis::train(*subjects);
  if (!model) {
    std::fprintf(stderr, "error: %s\n", model.error().message.c_str());
    return exit_code_for(model.error().code);
  }
  const std::string tmp = std::string(argv[2]) + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out << model->serialize();
    if (!out) {
      std::fprintf(stderr, "error: cannot write %s\n", tmp.c_str());
      return 1;
    }
  }
  if (std::rename(tmp.c_str(), argv[2]) != 0) {
    std::fprintf(stderr, "error: cannot rename %s to %s\n", tmp.c_str(), argv[2]);
    return 1;
  }
  std::printf("%zu subjects\n", subjects->size());
  for (int e = 0; e < 6; ++e) {
    std::printf("%-9s width %.4g  lambda %.3g  leave-one-out RMS %.4g (face radius 1)\n",
                std::string(transfer::kExpressions[e]).c_str(), model->width(e), model->lambda(e),
                model->loo_rms(e));
  }
  std::printf("wrote %s\n", argv[2]);
  return 0;
}
