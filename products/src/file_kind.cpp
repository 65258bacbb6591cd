#include "aosat/products/file_kind.hpp"

#include <hdf5.h>

#include <array>
#include <cstring>
#include <fstream>

namespace aosat::products {

ArchiveFileKind archive_file_kind(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return ArchiveFileKind::kMissing;
  // The 16-byte header of every SQLite 3 database (sqlite.org/fileformat.html, 1.3.1).
  static constexpr char kSqliteMagic[16] = "SQLite format 3";  // + its terminating NUL
  std::array<char, 16> head{};
  std::ifstream in(path, std::ios::binary);
  if (in.read(head.data(), head.size()) && std::memcmp(head.data(), kSqliteMagic, 16) == 0)
    return ArchiveFileKind::kCatalogue;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  // HDF5 finds its superblock signature at offset 0, 512, 1024, ... (a user block may precede).
  if (H5Fis_hdf5(path.c_str()) > 0) return ArchiveFileKind::kPassProduct;
  return ArchiveFileKind::kUnknown;
}

}  // namespace aosat::products
