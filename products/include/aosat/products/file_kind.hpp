// What an archive file is, by its content (not its name): a pass product (HDF5), a catalogue
// (SQLite), or neither. For tools that accept either (aosat experiments).
#pragma once

#include <filesystem>

namespace aosat::products {

enum class ArchiveFileKind {
  kMissing,      // no such file (or not a regular file)
  kPassProduct,  // an HDF5 file (read_summary says whether it is a readable pass product)
  kCatalogue,    // an SQLite 3 database file
  kUnknown,      // neither
};

ArchiveFileKind archive_file_kind(const std::filesystem::path& path);

}  // namespace aosat::products
