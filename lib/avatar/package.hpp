#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include <opencv2/core/types.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::avatar {

/// \brief avatar.json schema version this code reads and writes (docs/avatar.md).
inline constexpr int kPackageVersion = 1;
/// \brief The package's description file inside its folder.
inline constexpr const char* kPackageFile = "avatar.json";

/// \brief Loads an avatar package folder (avatar.json and its images). Every error names
/// the file, the JSON path (e.g. "/landmarks/12") and what to do. Changes nothing on disk.
Result<Avatar> load_package(const std::filesystem::path& dir);

/// \brief Parses avatar.json text; \p dir is where its image files are, \p origin the name
/// used in messages.
Result<Avatar> parse_package(const std::string& json_text, const std::filesystem::path& dir,
                             const std::string& origin);

/// \brief Checks \p points (the annotation at JSON path \p where) for an image of \p size:
/// finite, inside the image, not degenerate (all points on a line or a dot).
Result<void> validate_landmarks(const Landmarks& points, cv::Size size, const std::string& where);

/// \brief The avatar.json text for \p a, with its image stored as \p image_file.
std::string package_json(const Avatar& a, const std::string& image_file);

/// \brief Saves \p a as package \p folder_name under \p user_dir, atomically: written to a
/// hidden temporary folder, then renamed into place, so a failure leaves nothing behind
/// and an existing package is replaced only by a complete one. \p folder_name: letters,
/// digits, '.', '_', '-', not starting with '.'. Without \p overwrite an existing package
/// of that name is an error. Returns the package folder.
Result<std::filesystem::path> save_package(const Avatar& a, const std::filesystem::path& user_dir,
                                           std::string_view folder_name, bool overwrite = false);

/// \brief Whether \p name is usable as a package folder name (see save_package()).
bool valid_package_name(std::string_view name);

}  // namespace guise::avatar
