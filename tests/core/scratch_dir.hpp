// A fresh, empty folder per test under the build tree (test_scratch/<suite>/<test name>),
// with helpers to write a file into it and list what it holds.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>
#include "test_paths.hpp"

namespace dvs::test {

class ScratchDir : public ::testing::Test {
 protected:
  explicit ScratchDir(std::string suite) : suite_(std::move(suite)) {}
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::path(DVS_BINARY_DIR) / "test_scratch" / suite_ / info->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name), std::ios::binary) << text;
    return path(name);
  }
  /// The names in the folder, sorted.
  std::vector<std::string> files() const {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }
  std::string suite_;
  std::filesystem::path dir_;
};

}  // namespace dvs::test
