// The last few results computed from a sparsity structure, most recent
// first, shared by every solve of the process: a continuation solves the
// same structure in every stage and an MPC in every step, each time
// through a new Ipopt solve, and a result found here is not computed again.
// Solves on other threads share it, each with its own few structures (a
// continuation's coarse and fine meshes, the restoration phase's), so it
// holds kStructureCacheCapacity of them: two jobs of a grid that held only
// four would evict each other's and analyze anew on every solve (measured:
// each solve 2.5x slower with --jobs 2).
#ifndef IC_STRUCTURE_CACHE_HPP
#define IC_STRUCTURE_CACHE_HPP

#include <algorithm>
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

namespace ic {

constexpr size_t kStructureCacheCapacity = 32;

template <class T>
class StructureCache {
public:
    explicit StructureCache(size_t capacity) : capacity_(capacity) {}

    // The first entry `matches` accepts, moved to the front; null if none.
    template <class Match>
    std::shared_ptr<const T> Find(Match matches) {
        std::lock_guard<std::mutex> lock(mutex_);
        for (size_t i = 0; i < entries_.size(); ++i) {
            if (!matches(*entries_[i])) continue;
            std::rotate(entries_.begin(), entries_.begin() + static_cast<long>(i),
                        entries_.begin() + static_cast<long>(i) + 1);
            return entries_.front();
        }
        return nullptr;
    }

    // Adds an entry at the front, dropping the oldest beyond the capacity.
    void Insert(std::shared_ptr<const T> entry) {
        std::lock_guard<std::mutex> lock(mutex_);
        entries_.insert(entries_.begin(), std::move(entry));
        if (entries_.size() > capacity_) entries_.pop_back();
    }

    void Clear() {
        std::lock_guard<std::mutex> lock(mutex_);
        entries_.clear();
    }

private:
    size_t capacity_;
    std::mutex mutex_;
    std::vector<std::shared_ptr<const T>> entries_;
};

}  // namespace ic

#endif
