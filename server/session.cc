#include "server/session.h"

namespace morphd::server {

ShardLease::ShardLease(std::shared_ptr<Counts> counts, int shard)
    : counts_(std::move(counts)), shard_(shard) {
  (*counts_)[static_cast<size_t>(shard_)].fetch_add(1, std::memory_order_relaxed);
}

ShardLease::~ShardLease() {
  (*counts_)[static_cast<size_t>(shard_)].fetch_sub(1, std::memory_order_relaxed);
}

SequenceCheck ReplayWindow::Check(uint64_t seq) {
  if (seq == 0) return SequenceCheck::kMissing;
  if (seq > highest_) {
    const uint64_t shift = seq - highest_;
    seen_ = shift >= 64 ? 0 : seen_ << shift;
    seen_ |= 1;
    highest_ = seq;
    return SequenceCheck::kAccept;
  }
  const uint64_t age = highest_ - seq;
  if (age < 64 && (seen_ >> age) & 1) return SequenceCheck::kReplay;
  return SequenceCheck::kStale;
}

proto::SessionCounters Session::Counters() const {
  proto::SessionCounters c;
  c.set_observations(observations.load(std::memory_order_relaxed));
  c.set_actions(actions.load(std::memory_order_relaxed));
  c.set_degraded(degraded.load(std::memory_order_relaxed));
  c.set_shed(shed.load(std::memory_order_relaxed));
  c.set_invalid(invalid.load(std::memory_order_relaxed));
  c.set_dropped(dropped.load(std::memory_order_relaxed));
  return c;
}

bool SessionTable::Add(std::shared_ptr<Session> s, size_t max_sessions) {
  std::unique_lock lock(mutex_);
  if (sessions_.size() >= max_sessions) return false;
  const uint64_t id = s->id;
  return sessions_.emplace(id, std::move(s)).second;
}

void SessionTable::Remove(uint64_t id) {
  std::unique_lock lock(mutex_);
  sessions_.erase(id);
}

std::shared_ptr<Session> SessionTable::Find(uint64_t id) const {
  std::shared_lock lock(mutex_);
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

size_t SessionTable::size() const {
  std::shared_lock lock(mutex_);
  return sessions_.size();
}

std::vector<std::shared_ptr<Session>> SessionTable::All() const {
  std::shared_lock lock(mutex_);
  std::vector<std::shared_ptr<Session>> out;
  out.reserve(sessions_.size());
  for (const auto& [id, s] : sessions_) out.push_back(s);
  return out;
}

}  // namespace morphd::server
