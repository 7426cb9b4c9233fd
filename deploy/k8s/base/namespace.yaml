apiVersion: v1
kind: Namespace
metadata:
  name: pointmark
  labels:
    # The pod runs non-root, without privilege escalation or capabilities.
    pod-security.kubernetes.io/enforce: restricted
