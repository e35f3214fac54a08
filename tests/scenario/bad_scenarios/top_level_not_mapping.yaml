# field: (top level)
- name: a list
