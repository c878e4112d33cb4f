// Rebuilds models/texture_basis.txt: the grayscale texture basis of seed §VI-A (eq. 17-18),
// learned by least squares from the registry clip against the same subject's neutral
// (docs/models.md).
//   train_texture_basis [--data DIR] [--models DIR] [--out FILE]
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "render/texture_basis.hpp"
#include "models/training_data.hpp"

int main(int argc, char** argv) {
  namespace gr = guise::render;
  std::filesystem::path data = guise::track::default_data_dir();
  std::filesystem::path models;  // the tracker's models; empty: the default
  std::filesystem::path out = "texture_basis.txt";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--data") && i + 1 < argc) data = argv[++i];
    else if (!std::strcmp(argv[i], "--models") && i + 1 < argc) models = argv[++i];
    else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) out = argv[++i];
    else {
      std::fprintf(stderr, "usage: train_texture_basis [--data DIR] [--models DIR] [--out FILE]\n");
      return 64;
    }
  }
  auto clip = guise::track::tracked_clip(data, models);
  if (!clip) {
    std::fprintf(stderr, "train_texture_basis: %s\n", clip.error().message.c_str());
    return 66;
  }
  const auto split = gr::texture_training_split(*clip);
  gr::TextureTrainingReport rep;
  const auto basis = gr::train_texture_basis(split.train, split.held_out, &rep);
  if (basis.modes[0].empty()) {
    std::fprintf(stderr, "train_texture_basis: too few tracked frames (%zu)\n", split.train.size());
    return 65;
  }
  const std::string text = gr::serialize_texture_basis(basis);
  std::ofstream f(out, std::ios::binary);
  f << text;
  if (!f) {
    std::fprintf(stderr, "train_texture_basis: cannot write %s\n", out.c_str());
    return 73;
  }
  std::printf("wrote %s (%zu bytes): %d training / %d held-out frames; held-out texture change "
              "%.1f grey^2, %.1f after the model (%.1f%% explained); training %.1f -> %.1f\n",
              out.c_str(), text.size(), rep.train_frames, rep.held_out_frames,
              rep.held_out_mse_zero, rep.held_out_mse_model, 100 * rep.held_out_explained(),
              rep.train_mse_zero, rep.train_mse_model);
  return 0;
}
