#include "capture/receiver.hpp"

#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "io/error.hpp"
#include "ouster/imu_packet.hpp"
#include "ouster/lidar_packet.hpp"

namespace hisc::capture {

namespace {
constexpr int kMaxBatchesPerWake = 16;                 // then the other sockets get their turn
constexpr int64_t kImuPeriodNs = 10000000;             // the IMU sends 100 packets a second
constexpr int64_t kMocapMaxJump = 1000;                // 10 s of PN Studio frames; more is a restart
}  // namespace

Receiver::Receiver(ReceiverSockets sockets, Streams& streams, LogWriter& writer, Publisher& publisher,
                   MetadataHolder& metadata, MocapForms forms, std::vector<PacketListener> listeners)
    : sockets_{sockets.lidar, sockets.imu, sockets.mocap},
      streams_(streams),
      writer_(writer),
      publisher_(publisher),
      metadata_(metadata),
      listeners_(std::move(listeners)),
      attributor_(forms),
      mocap_gaps_(streams.all.size(), SequenceGaps(kMocapMaxJump)),
      seq_(streams.all.size(), 0) {
  epoll_fd_ = epoll_create1(EPOLL_CLOEXEC);
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (epoll_fd_ < 0 || wake_fd_ < 0) throw Error(std::string("receiver: epoll: ") + std::strerror(errno));
  for (int i = 0; i < 3; ++i) {
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.u32 = uint32_t(i);
    if (epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, sockets_[size_t(i)].fd, &ev) != 0)
      throw Error("receiver: UDP port " + std::to_string(sockets_[size_t(i)].port) + ": cannot be watched");
  }
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.u32 = 3;
  epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, wake_fd_, &ev);
}

Receiver::~Receiver() {
  for (auto& s : sockets_) close_udp_socket(s);
  if (epoll_fd_ >= 0) close(epoll_fd_);
  if (wake_fd_ >= 0) close(wake_fd_);
}

void Receiver::stop() {
  stopping_ = true;
  const uint64_t one = 1;
  if (write(wake_fd_, &one, sizeof one) < 0) {
  }
}

void Receiver::run() {
  epoll_event events[4];
  while (!stopping_) {
    const int n = epoll_wait(epoll_fd_, events, 4, 200);
    if (n < 0 && errno != EINTR) throw Error(std::string("receiver: epoll_wait: ") + std::strerror(errno));
    for (int i = 0; i < n; ++i)
      if (events[i].data.u32 < 3) drain(Socket(events[i].data.u32));
  }
  // What arrived before the stop is still logged: the sockets are read until they are empty (for at most a
  // second, as a sensor that keeps sending never leaves them empty).
  const int64_t deadline = mono_now_ns() + 1000000000;
  for (bool more = true; more && mono_now_ns() < deadline;) {
    more = false;
    for (Socket s : {kLidar, kImu, kMocap}) more = drain(s) || more;
  }
}

bool Receiver::drain(Socket which) {
  const UdpSocket& socket = sockets_[which];
  for (int b = 0; b < kMaxBatchesPerWake; ++b) {
    const int n = batch_.receive(socket);
    if (n == 0) return b > 0;
    refresh_metadata();
    const uint64_t generation = writer_.generation();
    if (generation != generation_) {
      generation_ = generation;
      std::fill(seq_.begin(), seq_.end(), 0);
    }
    // The kernel's count of datagrams it had to drop on this socket (a full receive buffer).
    const uint32_t drops = batch_.kernel_drops();
    if (drops > kernel_drops_[which]) {  // a batch that reports none leaves the count as it was
      const int stream = which == kLidar ? streams_.lidar : which == kImu ? streams_.imu : streams_.other_mocap;
      streams_.all[size_t(stream)]->drops.fetch_add(drops - kernel_drops_[which], std::memory_order_relaxed);
      kernel_drops_[which] = drops;
    }
    for (int i = 0; i < n; ++i) {
      if (which == kMocap)
        handle_mocap(batch_.datagram(i));
      else
        handle_ouster(which, batch_.datagram(i));
    }
  }
  return true;
}

void Receiver::refresh_metadata() {
  const uint64_t v = metadata_.version();
  if (v == metadata_version_) return;
  metadata_version_ = v;
  current_ = metadata_.get();
  lidar_gaps_.reset();
  imu_gaps_.reset();
  if (current_ && current_->format) {
    // Ids, sizes and types are checked here; the CRC-64 of every packet (8 % of a core at three times the
    // OS1-128's rate) is left to the decoders that read the log.
    check_format_ = *current_->format;
    check_format_.lidar_crc = check_format_.imu_crc = false;
    lidar_gaps_.emplace(*current_->format);
    const int per_packet = std::max(1, current_->format->imu_measurements_per_packet);
    imu_gaps_.emplace(current_->format->imu_has_header() ? kImuPeriodNs * per_packet : kImuPeriodNs);
  }
}

int64_t Receiver::next_seq(int stream) { return seq_[size_t(stream)]++; }

void Receiver::emit(int stream, const char* channel, int64_t real_ns, SharedBytes data) {
  publisher_.publish(channel, data);
  const Push p = writer_.push({channel, stream, real_ns / 1000, std::move(data)});
  if (p == Push::full) streams_.all[size_t(stream)]->drops.fetch_add(1, std::memory_order_relaxed);
}

void Receiver::handle_ouster(Socket which, const ReceivedDatagram& d) {
  const bool lidar = which == kLidar;
  const int stream = lidar ? streams_.lidar : streams_.imu;
  StreamHealth& health = *streams_.all[size_t(stream)];
  health.record(d.host_mono_ns, d.size);

  bool valid = false;
  if (current_ && current_->format && current_->info) {
    const auto& format = *current_->format;
    if (lidar) {
      valid = ouster::validate_lidar_packet(check_format_, *current_->info, d.data, d.size) == ouster::Reject::ok;
      if (valid) health.gaps.fetch_add(lidar_gaps_->add(d.data), std::memory_order_relaxed);
    } else {
      valid = ouster::validate_imu_packet(check_format_, *current_->info, d.data, d.size) == ouster::Reject::ok;
      if (valid) {
        imu_samples_.clear();
        ouster::parse_imu_samples(format, d.data, imu_samples_);
        if (!imu_samples_.empty())
          health.gaps.fetch_add(imu_gaps_->add(imu_samples_.front().timestamp), std::memory_order_relaxed);
      }
    }
    if (!valid) health.rejected.fetch_add(1, std::memory_order_relaxed);
  }

  const std::string source = address_text(d.from);
  emit(stream, lidar ? kChannelLidar : kChannelImu, d.host_real_ns,
       encode_raw_packet({d.host_mono_ns, d.host_real_ns}, next_seq(stream), sockets_[which].port, source, d.data,
                         d.size));
  if (!listeners_.empty()) {
    const SensorPacket packet{lidar ? PacketKind::lidar : PacketKind::imu, d.data, d.size, valid,
                              d.host_mono_ns, d.host_real_ns, current_};
    for (const auto& listener : listeners_) listener(packet);
  }
}

void Receiver::handle_mocap(const ReceivedDatagram& d) {
  const MocapAttribution a = attributor_.classify(d.from, d.data, d.size);
  const int stream = a.header.avatar_index < 0 ? streams_.other_mocap : streams_.mocap_stream(a.header.avatar_index);
  StreamHealth& health = *streams_.all[size_t(stream)];
  health.record(d.host_mono_ns, d.size);
  if (a.header.avatar_index < 0) health.rejected.fetch_add(1, std::memory_order_relaxed);
  if (!a.continuation && a.header.frame_index >= 0 && stream != streams_.other_mocap)
    health.gaps.fetch_add(mocap_gaps_[size_t(stream)].add(a.header.frame_index), std::memory_order_relaxed);
  emit(stream, kChannelMocap, d.host_real_ns,
       encode_mocap({d.host_mono_ns, d.host_real_ns}, next_seq(stream), sockets_[kMocap].port, address_text(d.from),
                    a.header, d.data, d.size));
  if (!listeners_.empty()) {
    const SensorPacket packet{PacketKind::mocap, d.data, d.size, a.header.avatar_index >= 0, d.host_mono_ns,
                              d.host_real_ns, current_, a.header.avatar_index};
    for (const auto& listener : listeners_) listener(packet);
  }
}

}  // namespace hisc::capture
