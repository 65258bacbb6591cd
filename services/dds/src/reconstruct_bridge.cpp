#include "aosat/dds/reconstruct_bridge.hpp"

#include <cmath>
#include <deque>
#include <type_traits>

namespace aosat::dds {

namespace {

// Sequences are lent from the vectors they describe: dds_write serialises before returning.
template <class Seq, class T>
void lend(Seq& seq, const std::vector<T>& v) {
  using Elem = std::remove_pointer_t<decltype(seq._buffer)>;
  static_assert(sizeof(Elem) == sizeof(T));
  seq._buffer = reinterpret_cast<Elem*>(const_cast<T*>(v.data()));
  seq._length = seq._maximum = static_cast<std::uint32_t>(v.size());
  seq._release = false;
}

template <class T, class Seq>
std::vector<T> copy(const Seq& seq) {
  std::vector<T> out(seq._length);
  for (std::uint32_t i = 0; i < seq._length; ++i) out[i] = static_cast<T>(seq._buffer[i]);
  return out;
}

char* text(const std::string& s) {
  return const_cast<char*>(s.c_str());
}
std::string text(const char* s) {
  return s ? s : "";
}

// What one write needs alive: the C structs of the nested sequences, and their strings.
struct Staging {
  std::vector<aosat_topics_SpinResult> spin;
  std::vector<aosat_topics_CameraResult> cameras;
  std::vector<aosat_topics_Tracks3dResult> tracks3d;
  std::deque<std::vector<aosat_topics_ProfileResult>> profiles;
  std::vector<aosat_topics_ExperimentResult> experiments;
  std::deque<std::vector<aosat_topics_ReconstructScalar>> scalars;
  std::deque<std::vector<aosat_topics_ReconstructSeries>> series;
};

void to_dds(const PassResult& r, aosat_topics_PassReconstruction& out, Staging& st) {
  out.pass_id = r.pass_id;
  out.replay = r.replay;
  out.product_pass = text(r.product_pass);
  out.software = text(r.tables.software);
  out.spin_state = text(r.tables.spin_state);
  if (r.tables.spin) {
    const auto& s = *r.tables.spin;
    aosat_topics_SpinResult o{};
    lend(o.time_tai_ns, s.time_tai_ns);
    lend(o.omega_BN_B, s.omega_BN_B);
    lend(o.omega_BN_B_sigma, s.omega_BN_B_sigma);
    lend(o.omega_dot_BN_B, s.omega_dot_BN_B);
    lend(o.omega_dot_BN_B_sigma, s.omega_dot_BN_B_sigma);
    lend(o.q_BN, s.q_BN);
    lend(o.attitude_sigma, s.attitude_sigma);
    lend(o.gyro_bias_IMU_A, s.gyro_bias[0]);
    lend(o.gyro_bias_IMU_A_sigma, s.gyro_bias_sigma[0]);
    lend(o.gyro_bias_IMU_B, s.gyro_bias[1]);
    lend(o.gyro_bias_IMU_B_sigma, s.gyro_bias_sigma[1]);
    lend(o.floor_acceleration_B, s.floor_acceleration_B);
    lend(o.floor_acceleration_sigma, s.floor_acceleration_sigma);
    for (std::size_t i = 0; i < 6; ++i) o.sample_counts[i] = s.sample_counts[i];
    o.model = text(s.model);
    st.spin.push_back(o);
  }
  lend(out.spin, st.spin);
  for (const auto& c : r.tables.cameras) {
    aosat_topics_CameraResult o{};
    o.camera = static_cast<std::uint8_t>(c.camera);
    lend(o.track_time_tai_ns, c.track_time_tai_ns);
    lend(o.track_id, c.track_id);
    lend(o.track_pixel, c.track_pixel);
    lend(o.track_radius, c.track_radius);
    lend(o.track_r_B, c.track_r_B);
    lend(o.bed_time_tai_ns, c.bed_time_tai_ns);
    lend(o.bed_height_z_B, c.bed_height_z_B);
    lend(o.bed_laser, c.bed_laser);
    lend(o.bed_image_no, c.bed_image_no);
    auto& profiles = st.profiles.emplace_back();
    for (const auto& p : c.profiles) {
      aosat_topics_ProfileResult q{};
      q.image_no = p.image_no;
      q.laser = static_cast<std::uint8_t>(p.laser);
      q.time_tai_ns = p.time_tai_ns;
      lend(q.points_B_m, p.points_B_m);
      profiles.push_back(q);
    }
    lend(o.profiles, profiles);
    st.cameras.push_back(o);
  }
  lend(out.cameras, st.cameras);
  if (r.tables.tracks3d) {
    const auto& t = *r.tables.tracks3d;
    aosat_topics_Tracks3dResult o{};
    o.camera_a = static_cast<std::uint8_t>(t.camera_a);
    o.camera_b = static_cast<std::uint8_t>(t.camera_b);
    o.method = text(t.method);
    lend(o.time_tai_ns, t.time_tai_ns);
    lend(o.track_id, t.track_id);
    lend(o.r_B, t.r_B);
    lend(o.cov_B, t.cov_B);
    lend(o.diameter, t.diameter);
    lend(o.velocity_track_id, t.velocity_track_id);
    lend(o.velocity_B, t.velocity_B);
    lend(o.velocity_cov_B, t.velocity_cov_B);
    st.tracks3d.push_back(o);
  }
  lend(out.tracks3d, st.tracks3d);
  for (const auto& e : r.science) {
    aosat_topics_ExperimentResult o{};
    o.experiment_id = e.experiment_id;
    o.kind = static_cast<std::uint8_t>(e.kind);
    o.kind_name = text(e.kind_name);
    o.start_tai_ns = e.start_tai_ns;
    o.stop_tai_ns = e.stop_tai_ns;
    o.analysis = text(e.analysis);
    o.status = text(e.status);
    o.summary = text(e.summary);
    o.method = text(e.method);
    lend(o.time_tai_ns, e.time_tai_ns);
    auto& scalars = st.scalars.emplace_back();
    for (const auto& s : e.scalars) scalars.push_back({text(s.name), s.value});
    lend(o.scalars, scalars);
    auto& series = st.series.emplace_back();
    for (const auto& s : e.series) {
      aosat_topics_ReconstructSeries q{};
      q.name = text(s.name);
      q.units = text(s.units);
      q.description = text(s.description);
      q.columns = static_cast<std::uint32_t>(s.columns);
      q.on_time_scale = s.on_time_scale;
      lend(q.values, s.values);
      series.push_back(q);
    }
    lend(o.series, series);
    st.experiments.push_back(o);
  }
  lend(out.experiments, st.experiments);
}

PassResult from_dds(const aosat_topics_PassReconstruction& in) {
  PassResult r;
  r.pass_id = in.pass_id;
  r.replay = in.replay;
  r.product_pass = text(in.product_pass);
  r.tables.software = text(in.software);
  r.tables.spin_state = text(in.spin_state);
  if (in.spin._length > 0) {
    const auto& o = in.spin._buffer[0];
    products::SpinTable s;
    s.time_tai_ns = copy<std::int64_t>(o.time_tai_ns);
    s.omega_BN_B = copy<double>(o.omega_BN_B);
    s.omega_BN_B_sigma = copy<double>(o.omega_BN_B_sigma);
    s.omega_dot_BN_B = copy<double>(o.omega_dot_BN_B);
    s.omega_dot_BN_B_sigma = copy<double>(o.omega_dot_BN_B_sigma);
    s.q_BN = copy<double>(o.q_BN);
    s.attitude_sigma = copy<double>(o.attitude_sigma);
    s.gyro_bias[0] = copy<double>(o.gyro_bias_IMU_A);
    s.gyro_bias_sigma[0] = copy<double>(o.gyro_bias_IMU_A_sigma);
    s.gyro_bias[1] = copy<double>(o.gyro_bias_IMU_B);
    s.gyro_bias_sigma[1] = copy<double>(o.gyro_bias_IMU_B_sigma);
    s.floor_acceleration_B = copy<double>(o.floor_acceleration_B);
    s.floor_acceleration_sigma = copy<double>(o.floor_acceleration_sigma);
    for (std::size_t i = 0; i < 6; ++i) s.sample_counts[i] = o.sample_counts[i];
    s.model = text(o.model);
    r.tables.spin = std::move(s);
  }
  for (std::uint32_t i = 0; i < in.cameras._length; ++i) {
    const auto& o = in.cameras._buffer[i];
    products::CameraTables c;
    c.camera = o.camera;
    c.track_time_tai_ns = copy<std::int64_t>(o.track_time_tai_ns);
    c.track_id = copy<double>(o.track_id);
    c.track_pixel = copy<double>(o.track_pixel);
    c.track_radius = copy<double>(o.track_radius);
    c.track_r_B = copy<double>(o.track_r_B);
    c.bed_time_tai_ns = copy<std::int64_t>(o.bed_time_tai_ns);
    c.bed_height_z_B = copy<double>(o.bed_height_z_B);
    c.bed_laser = copy<double>(o.bed_laser);
    c.bed_image_no = copy<double>(o.bed_image_no);
    for (std::uint32_t k = 0; k < o.profiles._length; ++k) {
      const auto& p = o.profiles._buffer[k];
      c.profiles.push_back({p.image_no, p.laser, p.time_tai_ns, copy<double>(p.points_B_m)});
    }
    r.tables.cameras.push_back(std::move(c));
  }
  if (in.tracks3d._length > 0) {
    const auto& o = in.tracks3d._buffer[0];
    products::Tracks3dTable t;
    t.camera_a = o.camera_a;
    t.camera_b = o.camera_b;
    t.method = text(o.method);
    t.time_tai_ns = copy<std::int64_t>(o.time_tai_ns);
    t.track_id = copy<double>(o.track_id);
    t.r_B = copy<double>(o.r_B);
    t.cov_B = copy<double>(o.cov_B);
    t.diameter = copy<double>(o.diameter);
    t.velocity_track_id = copy<double>(o.velocity_track_id);
    t.velocity_B = copy<double>(o.velocity_B);
    t.velocity_cov_B = copy<double>(o.velocity_cov_B);
    r.tables.tracks3d = std::move(t);
  }
  for (std::uint32_t i = 0; i < in.experiments._length; ++i) {
    const auto& o = in.experiments._buffer[i];
    products::ExperimentScience e;
    e.experiment_id = o.experiment_id;
    e.kind = o.kind;
    e.kind_name = text(o.kind_name);
    e.start_tai_ns = o.start_tai_ns;
    e.stop_tai_ns = o.stop_tai_ns;
    e.analysis = text(o.analysis);
    e.status = text(o.status);
    e.summary = text(o.summary);
    e.method = text(o.method);
    e.time_tai_ns = copy<std::int64_t>(o.time_tai_ns);
    for (std::uint32_t k = 0; k < o.scalars._length; ++k)
      e.scalars.push_back({text(o.scalars._buffer[k].name), o.scalars._buffer[k].value});
    for (std::uint32_t k = 0; k < o.series._length; ++k) {
      const auto& q = o.series._buffer[k];
      products::ScienceSeries s{text(q.name), text(q.units), text(q.description),
                                copy<double>(q.values)};
      s.columns = q.columns;
      s.on_time_scale = q.on_time_scale;
      e.series.push_back(std::move(s));
    }
    r.science.push_back(std::move(e));
  }
  return r;
}

}  // namespace

struct ReconstructPublisher::Impl {
  Topic<aosat_topics_PassReconstruction> topic;
  Writer<aosat_topics_PassReconstruction> writer;
};

ReconstructPublisher::ReconstructPublisher(const Node& node) {
  auto topic = node.topic<aosat_topics_PassReconstruction>(topic::kPassReconstruction);
  auto writer = node.writer(topic);
  impl_ = std::make_unique<Impl>(Impl{std::move(topic), std::move(writer)});
}
ReconstructPublisher::~ReconstructPublisher() = default;

bool ReconstructPublisher::publish(const PassResult& result) {
  aosat_topics_PassReconstruction out{};
  Staging staging;
  to_dds(result, out, staging);
  return impl_->writer.write(out) == WriteResult::kOk;
}

bool ReconstructPublisher::wait_for_acks(std::chrono::nanoseconds timeout) const {
  return impl_->writer.wait_for_acks(timeout);
}

struct ReconstructSubscriber::Impl {
  Topic<aosat_topics_PassReconstruction> topic;
  Reader<aosat_topics_PassReconstruction> reader;
  WaitSet waitset;
};

ReconstructSubscriber::ReconstructSubscriber(const Node& node) {
  auto topic = node.topic<aosat_topics_PassReconstruction>(topic::kPassReconstruction);
  auto reader = node.reader(topic);
  WaitSet ws(node.participant());
  ws.attach_data(reader, 0);
  impl_ = std::make_unique<Impl>(Impl{std::move(topic), std::move(reader), std::move(ws)});
}
ReconstructSubscriber::~ReconstructSubscriber() = default;

std::vector<PassResult> ReconstructSubscriber::take(std::chrono::milliseconds timeout) {
  impl_->waitset.wait(timeout);
  std::vector<PassResult> out;
  impl_->reader.take_each([&](const aosat_topics_PassReconstruction& in, const dds_sample_info_t&) {
    out.push_back(from_dds(in));
  });
  return out;
}

aosat_topics_SpinState spin_state_of(const products::SpinTable& s, std::size_t i,
                                     std::uint32_t pass_id, bool replay) {
  aosat_topics_SpinState o{};
  o.pass_id = pass_id;
  o.replay = replay;
  o.t_tai_ns = s.time_tai_ns[i];
  for (int k = 0; k < 4; ++k) o.q_BN[k] = s.q_BN[4 * i + k];
  for (int k = 0; k < 3; ++k) {
    o.omega_BN_B_rad_s[k] = s.omega_BN_B[3 * i + k];
    o.omega_dot_BN_B_rad_s2[k] = s.omega_dot_BN_B[3 * i + k];
    o.sigma_omega_rad_s[k] = s.omega_BN_B_sigma[3 * i + k];
  }
  const double* a = &s.floor_acceleration_B[3 * i];
  o.g_floor_m_s2 = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  return o;
}

}  // namespace aosat::dds
