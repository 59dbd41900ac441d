# kubectl apply -k deploy/k8s   (after editing secret.yaml or creating the Secret yourself)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: dexgrasp
resources:
  - namespace.yaml
  - configmap.yaml
  - secret.yaml
  - coordinator.yaml
  - worker.yaml
images:
  - name: dexgrasp
    newName: dexgrasp
    newTag: latest
