#include "reconstruct_results.hpp"

#include "aosat/products/experiment_science.hpp"
#include "aosat/products/reconstruct_product.hpp"

namespace aosat::archiverd {

ReconstructResults::ReconstructResults(const dds::Node& node, std::string pass_name, bool replay)
    : sub_(node), pass_name_(std::move(pass_name)), replay_(replay) {}

void ReconstructResults::poll() {
  for (auto& r : sub_.take(std::chrono::milliseconds(0)))
    if (r.product_pass == pass_name_ && r.replay == replay_) result_ = std::move(r);
}

std::string ReconstructResults::write_into(const std::filesystem::path& product,
                                           std::chrono::milliseconds wait,
                                           const std::atomic<bool>& stop) {
  const auto end = std::chrono::steady_clock::now() + wait;
  while (!result_ && !stop.load() && std::chrono::steady_clock::now() < end) {
    for (auto& r : sub_.take(std::chrono::milliseconds(100)))
      if (r.product_pass == pass_name_ && r.replay == replay_) result_ = std::move(r);
  }
  if (!result_)
    return "no reconstruction of " + pass_name_ + " arrived within " +
           std::to_string(wait.count() / 1000.0) + " s: the product has no /reconstruct";
  products::write_reconstruct(product, result_->tables);
  products::write_experiment_science(product, result_->science);
  return "wrote /reconstruct from " + result_->tables.software + " (" +
         std::to_string(result_->tables.cameras.size()) + " cameras, " +
         std::to_string(result_->science.size()) + " experiments, spin " +
         (result_->tables.spin ? "smoothed" : "skipped") + ")";
}

}  // namespace aosat::archiverd
