// The last few results computed from a sparsity structure, most recent
// first, shared by the solves of a thread: a continuation solves the
// same structure in every stage and an MPC in every step, each time
// through a new Ipopt solve, and a result found here is not computed again.
// Each thread keeps its own (see kStructureCacheCapacity).
#ifndef IC_STRUCTURE_CACHE_HPP
#define IC_STRUCTURE_CACHE_HPP

#include <algorithm>
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

namespace ic {

// Per thread: a continuation's coarse and fine meshes and the restoration
// phase's systems. One cache shared by the threads of a grid, this size,
// made the jobs evict each other's structures (each solve 2.5x slower
// with --jobs 2); per thread, no job waits for another's lock either.
constexpr size_t kStructureCacheCapacity = 4;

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
