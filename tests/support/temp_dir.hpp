// Scratch files for tests: a fresh directory per test (parallel ctest runs never share files),
// and whole-file reads and writes.
#pragma once
#include <filesystem>
#include <string>

namespace plateau::test {

/// A fresh directory under the system temp dir, removed with everything in it on destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "plateau-test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }
  /// Writes `text` to the file `name` in this directory (binary, replacing it).
  void write(const std::string& name, const std::string& text) const;

 private:
  std::filesystem::path path_;
};

/// The bytes of a file ("" when it cannot be read).
std::string read_file(const std::filesystem::path& path);
/// Writes `bytes` to `path` (binary, replacing it).
void write_file(const std::filesystem::path& path, const std::string& bytes);

}  // namespace plateau::test
