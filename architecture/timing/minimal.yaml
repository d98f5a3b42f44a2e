# The smallest timing-only model: two periodic tasks on one fixed-priority CPU.
duration: 4200 ms
cpus:
  - {name: cpu0, scheduler: fixed_priority}
tasks:
  - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}
  - {name: t2, cpu: cpu0, period: 12 ms, wcet: 3 ms, priority: 2}
